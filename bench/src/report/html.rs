//! The run folder's `index.html`: the report a browser opens, offline.
//!
//! The page is the run's `table.md` (Table I with intervals and the paper's numbers, the
//! orderings, posture shares, paired differences, stage wall times) rendered to HTML, then every
//! plot of the run inlined as SVG, then the provenance manifest. Nothing is fetched: no scripts,
//! no style sheets, no images outside the page, so it reads the same from a cluster's scratch
//! folder copied to a laptop.

use base64::Engine as _;
use base64::engine::general_purpose::STANDARD;
use std::fmt::Write as _;

/// Escapes text for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// Markdown (with tables) to HTML.
pub fn markdown_to_html(md: &str) -> String {
    use pulldown_cmark::{Options, Parser, html};
    let parser = Parser::new_ext(md, Options::ENABLE_TABLES);
    let mut out = String::new();
    html::push_html(&mut out, parser);
    out
}

/// One plot of the page: its file (relative to the run folder) and its SVG text.
#[derive(Debug, Clone)]
pub struct PagePlot {
    /// The file, relative to the run folder (`plots/…svg`).
    pub file: String,
    /// The SVG document.
    pub svg: String,
}

/// A rendered episode for the page: its contact sheet (inline) and its MP4 (beside the page).
#[derive(Debug, Clone, PartialEq)]
pub struct PageVideo {
    /// The episode's file stem (`<family>-<method>-task<T>-seed<S>`).
    pub name: String,
    /// The contact sheet's PNG bytes.
    pub sheet_png: Vec<u8>,
    /// The MP4's path relative to the page, when one was encoded.
    pub mp4: Option<String>,
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;\
color:#222;line-height:1.4}table{border-collapse:collapse;margin:1em 0;font-size:0.9em}\
th,td{border:1px solid #bbb;padding:0.25em 0.5em;text-align:left}th{background:#eee}\
figure{margin:1.5em 0}figure svg{max-width:100%;height:auto;border:1px solid #ddd}\
figcaption{font-size:0.85em;color:#555}figure img,figure video{max-width:100%;\
border:1px solid #ddd}pre{background:#f6f6f6;padding:1em;overflow:auto;\
font-size:0.8em}";

/// The whole page: `title`, the report's Markdown, the plots, the videos, and the manifest's
/// JSON.
pub fn index_html(
    title: &str,
    md: &str,
    plots: &[PagePlot],
    videos: &[PageVideo],
    manifest_json: &str,
) -> String {
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n",
        escape(title)
    );
    s.push_str(&markdown_to_html(md));
    if !plots.is_empty() {
        s.push_str("<h2>Plots</h2>\n");
        for p in plots {
            // An SVG file may open with an XML declaration, which is not allowed inside HTML.
            let svg = p.svg.trim_start();
            let svg = match svg.strip_prefix("<?xml") {
                Some(rest) => rest.split_once("?>").map_or(rest, |(_, r)| r).trim_start(),
                None => svg,
            };
            let _ = write!(
                s,
                "<figure>\n{svg}\n<figcaption>{}</figcaption>\n</figure>\n",
                escape(&p.file)
            );
        }
    }
    if !videos.is_empty() {
        s.push_str("<h2>Videos</h2>\n");
        for v in videos {
            let sheet = format!("data:image/png;base64,{}", STANDARD.encode(&v.sheet_png));
            let name = escape(&v.name);
            s.push_str("<figure>\n");
            if let Some(mp4) = &v.mp4 {
                let _ = writeln!(
                    s,
                    "<video controls preload=\"metadata\" src=\"{}\"></video>",
                    escape(mp4)
                );
            }
            let _ = writeln!(
                s,
                "<img alt=\"contact sheet of {name}\" src=\"{sheet}\">\n<figcaption>{name}: \
                 evenly spaced frames{}</figcaption>\n</figure>",
                v.mp4
                    .as_ref()
                    .map(|m| format!(", the video in {}", escape(m)))
                    .unwrap_or_default()
            );
        }
    }
    let _ = write!(
        s,
        "<h2>Manifest</h2>\n<details><summary>manifest.json: provenance, configuration, seeds, \
         stage keys and wall times</summary>\n<pre>{}</pre>\n</details>\n</body>\n</html>\n",
        escape(manifest_json)
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_renders_tables_inlines_plots_and_fetches_nothing() {
        let md = "# Table I\n\n| a | b |\n|---|---|\n| 1 < 2 | x |\n";
        let plots = [PagePlot {
            file: "plots/x.svg".into(),
            svg: "<?xml version=\"1.0\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\"><rect/></svg>"
                .into(),
        }];
        let videos = [PageVideo {
            name: "toy-mac-task0-seed0".into(),
            sheet_png: vec![0x89, b'P', b'N', b'G'],
            mp4: Some("videos/toy-mac-task0-seed0.mp4".into()),
        }];
        let page = index_html("run <1>", md, &plots, &videos, "{\"k\": \"<v>\"}");
        assert!(page.starts_with("<!DOCTYPE html>"));
        assert!(page.contains("<title>run &lt;1&gt;</title>"));
        assert!(
            page.contains("<table>") && page.contains("<td>1 &lt; 2</td>"),
            "{page}"
        );
        assert!(
            page.contains("<figure>\n<svg"),
            "the XML declaration is dropped: {page}"
        );
        assert!(page.contains("{&quot;k&quot;: &quot;&lt;v&gt;&quot;}"));
        assert!(!page.contains("src=\"http") && !page.contains("href=\"http"));
        // The contact sheet inline (the four bytes in base64), the video beside the page.
        assert!(
            page.contains("src=\"data:image/png;base64,iVBORw==\""),
            "{page}"
        );
        assert!(page.contains(
            "<video controls preload=\"metadata\" src=\"videos/toy-mac-task0-seed0.mp4\">"
        ));
        assert!(!index_html("t", md, &plots, &[], "{}").contains("<h2>Videos</h2>"));
    }
}

//! The commands behind the published figures: `publish`, `docs` and `deviations`.

use anyhow::{Context, Result, bail};
use mac_bench::ConfigLoader;
use mac_bench::deviations::{self, Reasons};

use crate::{ConfigArgs, DocsArgs, PublishArgs, configure, preset, preset_path, root};

/// `mac-bench publish`.
pub fn cmd_publish(args: &PublishArgs) -> Result<()> {
    let results = args
        .results
        .clone()
        .unwrap_or_else(|| root().join("results"));
    for dir in mac_bench::results::publish(&args.dir, &results, &args.name)? {
        println!("published {}", dir.display());
    }
    println!("now run `mac-bench docs` to regenerate the pages");
    Ok(())
}

/// `mac-bench docs`.
pub fn cmd_docs(args: &DocsArgs) -> Result<()> {
    if args.check {
        let stale: Vec<String> = mac_bench::results::generated_pages(root())?
            .into_iter()
            .filter(|(rel, text)| {
                std::fs::read_to_string(root().join(rel)).ok().as_deref() != Some(text.as_str())
            })
            .map(|(rel, _)| rel.display().to_string())
            .collect();
        if stale.is_empty() {
            println!("generated pages are up to date");
            return Ok(());
        }
        eprintln!("out of date (run `mac-bench docs`): {}", stale.join(", "));
        std::process::exit(1);
    }
    let changed = mac_bench::results::write_pages(root())?;
    if changed.is_empty() {
        println!("generated pages are up to date");
    }
    for rel in changed {
        println!("wrote {}", rel.display());
    }
    Ok(())
}

/// `mac-bench deviations`.
pub fn cmd_deviations(args: &ConfigArgs) -> Result<()> {
    let (loader, path, factory) = preset(args)?;
    let cfg = configure(loader, factory.as_ref(), args, &[])?;
    let paper_path = preset_path("paper");
    let paper = ConfigLoader::from_file(&paper_path)?.build()?;
    let reasons_path = root().join("presets/reasons.toml");
    let text = std::fs::read_to_string(&reasons_path)
        .with_context(|| format!("reading {}", reasons_path.display()))?;
    let reasons = Reasons::from_toml(&text, &reasons_path.display().to_string())?;
    let name = path
        .file_stem()
        .map_or_else(|| args.preset.clone(), |s| s.to_string_lossy().into_owned());
    let rows = deviations::deviations(&name, &cfg, &paper, &reasons)?;
    let families: Vec<String> = cfg
        .families
        .iter()
        .filter(|f| paper.families.contains(f))
        .cloned()
        .collect();
    print!("{}", deviations::markdown(&rows, &families));
    let missing = rows.iter().filter(|r| r.reason.is_none()).count();
    if missing > 0 {
        bail!(
            "{missing} differing fields have no reason in {}",
            reasons_path.display()
        );
    }
    Ok(())
}

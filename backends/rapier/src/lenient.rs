//! A lenient pre-pass over URDF text, so files that ROS tools and the common simulators load
//! load here too: it runs before `urdf-rs`, which is strict.
//!
//! - Inside `<geometry>`, only the first shape element (`box`, `cylinder`, `sphere`, `capsule`,
//!   `mesh`) is kept; anything else (a `<material>` written there by mistake) is dropped.
//! - A number attribute whose text is not a number but starts with one is read as that number,
//!   as C's `strtod` (and so PyBullet and MuJoCo) do: `-1.57.` is −1.57.
//! - A `<collision>` or `<visual>` whose `<mesh>` has no `filename` is dropped (there is nothing
//!   to load), and so is a `<texture>` without one (materials are not simulated).
//! - A `<mimic>` on a fixed joint is dropped: a fixed joint has nothing to couple.
//! - Xacro files are refused with a message saying to expand them first: expanding needs ROS's
//!   `xacro` tool. A file is xacro when it uses xacro (an element such as `<xacro:macro>`, or a
//!   `$(…)`/`${…}` substitution) outside comments, not when its root merely declares the xacro
//!   namespace, which the tool leaves in the files it expands.
//!
//! Every change is reported as a note.

use xml::{Element, Xml};

/// Attributes that hold one or more numbers.
const NUMERIC_ATTRIBUTES: &[&str] = &[
    "xyz",
    "rpy",
    "quat_xyzw",
    "size",
    "radius",
    "length",
    "scale",
    "value",
    "ixx",
    "ixy",
    "ixz",
    "iyy",
    "iyz",
    "izz",
    "lower",
    "upper",
    "effort",
    "velocity",
    "damping",
    "friction",
    "multiplier",
    "offset",
    "soft_lower_limit",
    "soft_upper_limit",
    "k_position",
    "k_velocity",
    "rising",
    "falling",
    "rgba",
];

const SHAPES: &[&str] = &["box", "cylinder", "sphere", "capsule", "mesh"];

/// The URDF text made acceptable to `urdf-rs`, with notes on what was changed; `Err` for xacro
/// files and malformed XML.
pub(crate) fn prepare(text: &str) -> Result<(String, Vec<String>), String> {
    if let Some(sign) = xacro_use(text) {
        return Err(format!(
            "this is a xacro file (it contains `{sign}`): expand it to plain URDF first, e.g. \
             `xacro robot.urdf.xacro > robot.urdf` (ROS's xacro tool; pass the arguments its \
             `$(arg …)`/`$(optenv …)` substitutions need)"
        ));
    }
    let mut root: Element = text.parse().map_err(|e| format!("malformed URDF: {e}"))?;
    let mut notes = Vec::new();
    fix(&mut root, &mut notes);
    Ok((root.to_string(), notes))
}

/// The first sign that `text` uses xacro, outside XML comments: a `<xacro:…>` element or a
/// `$(…)`/`${…}` substitution.
fn xacro_use(text: &str) -> Option<&'static str> {
    let mut rest = text;
    while !rest.is_empty() {
        let (live, after) = match rest.find("<!--") {
            Some(i) => {
                let end = rest[i + 4..]
                    .find("-->")
                    .map_or(rest.len(), |j| i + 4 + j + 3);
                (&rest[..i], &rest[end..])
            }
            None => (rest, ""),
        };
        if let Some(sign) = ["<xacro:", "$(", "${"]
            .into_iter()
            .find(|s| live.contains(s))
        {
            return Some(sign);
        }
        rest = after;
    }
    None
}

/// Whether a `<collision>` or `<visual>` holds a `<mesh>` without a `filename`.
fn mesh_without_filename(e: &Element) -> bool {
    (e.name == "collision" || e.name == "visual")
        && e.get_children("geometry", None).any(|g| {
            g.get_children("mesh", None)
                .any(|m| m.get_attribute("filename", None).is_none())
        })
}

fn fix(e: &mut Element, notes: &mut Vec<String>) {
    for ((name, _), value) in e.attributes.iter_mut() {
        if NUMERIC_ATTRIBUTES.contains(&name.as_str())
            && let Some(fixed) = fix_numbers(value)
        {
            notes.push(format!(
                "<{} {name}=\"{value}\"> read as \"{fixed}\"",
                e.name
            ));
            *value = fixed;
        }
    }
    if e.name == "link" {
        let link = e.get_attribute("name", None).unwrap_or("").to_string();
        e.children.retain(|c| match c {
            Xml::ElementNode(c) if mesh_without_filename(c) => {
                notes.push(format!(
                    "link `{link}`: a <{}> whose <mesh> has no filename ignored",
                    c.name
                ));
                false
            }
            _ => true,
        });
    }
    if e.name == "material" {
        e.children.retain(|c| match c {
            Xml::ElementNode(c)
                if c.name == "texture" && c.get_attribute("filename", None).is_none() =>
            {
                notes.push("<texture> without filename ignored".to_string());
                false
            }
            _ => true,
        });
    }
    if e.name == "joint" && e.get_attribute("type", None) == Some("fixed") {
        let joint = e.get_attribute("name", None).unwrap_or("").to_string();
        e.children.retain(|c| match c {
            Xml::ElementNode(c) if c.name == "mimic" => {
                notes.push(format!("<mimic> of fixed joint `{joint}` ignored"));
                false
            }
            _ => true,
        });
    }
    if e.name == "geometry" {
        let mut kept = false;
        let parent = e.name.clone();
        e.children.retain(|c| match c {
            Xml::ElementNode(c) if !kept && SHAPES.contains(&c.name.as_str()) => {
                kept = true;
                true
            }
            Xml::ElementNode(c) => {
                notes.push(format!("<{}> inside <{parent}> ignored", c.name));
                false
            }
            _ => true,
        });
    }
    for c in &mut e.children {
        if let Xml::ElementNode(c) = c {
            fix(c, notes);
        }
    }
}

/// The whitespace-separated numbers of `value` with each token cut to its longest numeric
/// prefix, or `None` if nothing needed cutting (or a token has no numeric prefix at all, which
/// is left for the parser to report).
fn fix_numbers(value: &str) -> Option<String> {
    let mut changed = false;
    let mut out = Vec::new();
    for tok in value.split_whitespace() {
        if tok.parse::<f64>().is_ok() {
            out.push(tok);
            continue;
        }
        let prefix = (1..tok.len())
            .rev()
            .filter(|i| tok.is_char_boundary(*i))
            .map(|i| &tok[..i])
            .find(|p| p.parse::<f64>().is_ok())?;
        out.push(prefix);
        changed = true;
    }
    changed.then(|| out.join(" "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_keep_their_longest_numeric_prefix() {
        assert_eq!(fix_numbers("-1.57."), Some("-1.57".into()));
        assert_eq!(fix_numbers("0 1.5.0 2"), Some("0 1.5 2".into()));
        assert_eq!(fix_numbers("1 2 3"), None);
        assert_eq!(fix_numbers("abc"), None);
    }

    #[test]
    fn stray_geometry_children_are_dropped() {
        let (t, notes) = prepare(
            "<robot name=\"r\"><link name=\"a\"><visual><geometry><box size=\"1 1 1\"/>\
             <material name=\"m\"/></geometry></visual></link></robot>",
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert!(!t.contains("material"), "{t}");
        assert_eq!(notes.len(), 1);
    }

    #[test]
    fn xacro_is_refused() {
        let e = prepare(
            "<robot xmlns:xacro=\"http://www.ros.org/wiki/xacro\"><xacro:include filename=\"a\"/>\
             </robot>",
        )
        .unwrap_err();
        assert!(e.contains("expand") && e.contains("<xacro:"), "{e}");
    }

    #[test]
    fn textures_without_filename_and_mimics_of_fixed_joints_are_dropped() {
        let (t, notes) = prepare(
            "<robot name=\"r\"><material name=\"m\"><texture/></material>\
             <joint name=\"f\" type=\"fixed\"><mimic joint=\"g\"/></joint></robot>",
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert!(!t.contains("texture") && !t.contains("mimic"), "{t}");
        assert_eq!(notes.len(), 2, "{notes:?}");
    }

    #[test]
    fn xacro_signs_inside_comments_are_ignored() {
        assert_eq!(xacro_use("<!-- <xacro:macro> ${x} --><robot/>"), None);
        assert_eq!(xacro_use("<!-- a --><robot a=\"${x}\"/>"), Some("${"));
        assert_eq!(xacro_use("<robot><!-- unterminated $(arg x)"), None);
        assert_eq!(
            xacro_use("<robot xmlns:xacro=\"http://www.ros.org/wiki/xacro\"/>"),
            None
        );
    }
}

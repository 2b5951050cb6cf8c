//! docs/rig.md's field tables, rendered from the field table (`schema`), so the page cannot
//! drift from the reader: the tables sit between marker comments
//! (`<!-- BEGIN GENERATED TABLE name ... -->` ... `<!-- END GENERATED TABLE name -->`) and a
//! test in compute/tests/rig.rs compares them with [`doc_tables`], rewriting them when asked.

use super::schema::{Field, Group, Kind, Range, BLOCKER_FIELDS, FIELDS, TYPES};
use super::write::value_text;

/// Each generated table of docs/rig.md: its marker name and its Markdown.
pub fn doc_tables() -> Vec<(&'static str, String)> {
    vec![
        ("light", light_table()),
        ("components", components_table()),
        ("types", types_table()),
        ("blockers", blockers_table()),
        ("shadows", shadows_table()),
    ]
}

/// `doc` with each generated table replaced by [`doc_tables`]' (the text between the markers);
/// `Err` names a marker that is missing.
pub fn update_doc_tables(doc: &str) -> Result<String, String> {
    let mut out = doc.to_string();
    for (name, table) in doc_tables() {
        let begin = format!("<!-- BEGIN GENERATED TABLE {name} ");
        let end = format!("<!-- END GENERATED TABLE {name} -->");
        let b = out.find(&begin).ok_or_else(|| format!("no \"{begin}...-->\" line"))?;
        let body = b + out[b..].find('\n').ok_or_else(|| format!("the \"{begin}\" marker ends the file"))? + 1;
        let e = body + out[body..].find(&end).ok_or_else(|| format!("no \"{end}\" after \"{begin}\""))?;
        out.replace_range(body..e, &table);
    }
    Ok(out)
}

fn code(name: &str) -> String {
    format!("`{name}`")
}

/// The default as the docs write it: the table's words, or the value of a default component.
fn default_text(f: &Field) -> String {
    if let Some(d) = f.default {
        return d.to_string();
    }
    f.default_value().map_or(String::new(), |v| value_text(&v))
}

fn range_text(kind: Kind, range: Range) -> String {
    let r = range.doc();
    match (kind, r.is_empty()) {
        (_, true) => String::new(),
        (Kind::Vector2 | Kind::Vector3, false) => format!("each {r}"),
        (_, false) => r,
    }
}

fn types_text(f: &Field) -> String {
    let types: Vec<&str> = f.types().iter().map(|t| t.name()).collect();
    types.join(", ")
}

fn row(cells: &[String]) -> String {
    format!("| {} |\n", cells.join(" | "))
}

fn header(names: &[&str]) -> String {
    let mut s = row(&names.iter().map(|n| n.to_string()).collect::<Vec<_>>());
    s.push_str(&format!("|{}\n", "---|".repeat(names.len())));
    s
}

fn light_table() -> String {
    let mut s = header(&["field", "value", "default", "rule"]);
    for f in FIELDS.iter().filter(|f| f.group == Group::Base) {
        let mut rule = Vec::new();
        if !f.only.is_empty() {
            let types: Vec<String> = f.only.iter().map(|t| code(t.name())).collect();
            rule.push(format!("{} only", types.join(", ")));
        }
        let r = range_text(f.kind, f.range);
        if !r.is_empty() {
            rule.push(r);
        }
        rule.push(f.doc.to_string());
        s.push_str(&row(&[code(f.name), f.value_text(), default_text(f), rule.join("; ")]));
    }
    s
}

fn components_table() -> String {
    let mut s = header(&["component", "fields (default)", "rules"]);
    for g in Group::COMPONENTS {
        let fields: Vec<&Field> = FIELDS.iter().filter(|f| f.group == g).collect();
        let listed: Vec<String> = fields.iter().map(|f| format!("{} ({})", code(f.name), default_text(f))).collect();
        // Fields of one range together, in the order their ranges first appear.
        let mut ranges: Vec<(String, Vec<&str>)> = Vec::new();
        for f in &fields {
            let r = range_text(f.kind, f.range);
            if r.is_empty() {
                continue;
            }
            match ranges.iter_mut().find(|(text, _)| *text == r) {
                Some((_, names)) => names.push(f.name),
                None => ranges.push((r, vec![f.name])),
            }
        }
        let mut rules: Vec<String> = ranges.into_iter().map(|(r, names)| format!("{} {r}", names.join(", "))).collect();
        if !g.rule().is_empty() {
            rules.push(g.rule().to_string());
        }
        s.push_str(&row(&[g.name().to_string(), listed.join(", "), rules.join("; ")]));
    }
    s
}

fn types_table() -> String {
    let mut names = vec![""];
    names.extend(Group::COMPONENTS.iter().map(|g| g.name()));
    let mut s = header(&names);
    for t in TYPES {
        let mut cells = vec![t.name().to_string()];
        for g in Group::COMPONENTS {
            cells.push(if g.allowed_on(t) { "yes".into() } else { String::new() });
        }
        s.push_str(&row(&cells));
    }
    s
}

fn blockers_table() -> String {
    let mut s = header(&["field", "value", "default", "rule"]);
    for f in BLOCKER_FIELDS {
        let default = f.default.map_or_else(|| value_text(&f.default_value()), str::to_string);
        let r = range_text(f.kind, f.range);
        let rule = if r.is_empty() { f.doc.to_string() } else { format!("{r}; {}", f.doc) };
        s.push_str(&row(&[code(f.name), f.kind.doc(), default, rule]));
    }
    s
}

fn shadows_table() -> String {
    let mut s = header(&["field", "value (default)", "types", "rule and meaning"]);
    for f in FIELDS.iter().filter(|f| f.group == Group::Shadow) {
        let r = range_text(f.kind, f.range);
        let rule = if r.is_empty() { f.doc.to_string() } else { format!("{r}; {}", f.doc) };
        let value = format!("{} ({})", f.value_text(), default_text(f));
        s.push_str(&row(&[code(f.name), value, types_text(f), rule]));
    }
    s
}

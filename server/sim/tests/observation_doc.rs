//! `docs/observation.md` against the code: each of its tables lists, one row per part, the
//! names `ObsLayout` gives the `[env]` section written in the TOML block above the table,
//! with the right indices and D, so that the document cannot drift from the observation.

use quadzen_sim::env::ObsLayout;
use quadzen_sim::scenario::{ActionMode, AttitudeRepr, EnvSpec};

const DOC: &str = include_str!("../../../docs/observation.md");

/// One documented layout: the `[env]` it is for, the D the text states, and its rows as
/// (first index, last index, names).
struct Documented {
    spec: EnvSpec,
    stated_len: Option<usize>,
    rows: Vec<(usize, usize, Vec<String>)>,
}

#[derive(serde::Deserialize)]
struct EnvTable {
    env: EnvSpec,
}

fn index_range(cell: &str) -> (usize, usize) {
    let parse = |s: &str| s.trim().parse::<usize>().unwrap_or_else(|e| panic!("index {s:?}: {e}"));
    match cell.split_once('–') {
        Some((a, b)) => (parse(a), parse(b)),
        None => (parse(cell), parse(cell)),
    }
}

/// The backquoted words of a table cell.
fn quoted(cell: &str) -> Vec<String> {
    cell.split('`').skip(1).step_by(2).map(str::to_string).collect()
}

fn documented() -> Vec<Documented> {
    let mut out: Vec<Documented> = Vec::new();
    let mut lines = DOC.lines();
    while let Some(line) = lines.next() {
        if line.trim() == "```toml" {
            let block: Vec<&str> = lines.by_ref().take_while(|l| l.trim() != "```").collect();
            let spec = toml::from_str::<EnvTable>(&block.join("\n")).expect("the TOML block is an [env] section").env;
            out.push(Documented { spec, stated_len: None, rows: Vec::new() });
            continue;
        }
        let Some(doc) = out.last_mut() else { continue };
        if let Some(rest) = line.split("D = ").nth(1) {
            let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
            assert!(doc.stated_len.is_none(), "two D = under one [env]: {line}");
            doc.stated_len = Some(digits.parse().expect("D = a number"));
        }
        let cells: Vec<&str> = line.trim().trim_matches('|').split('|').map(str::trim).collect();
        let is_row = line.starts_with('|') && cells.len() == 3;
        if is_row && cells[0] != "index" && !cells[0].starts_with("---") {
            let (first, last) = index_range(cells[0]);
            doc.rows.push((first, last, quoted(cells[1])));
        }
    }
    out
}

#[test]
fn each_documented_table_is_the_layout_of_its_env_section() {
    let docs = documented();
    assert!(!docs.is_empty(), "no [env] blocks in docs/observation.md");
    for doc in &docs {
        let layout = ObsLayout::new(&doc.spec);
        let parts: Vec<_> = layout.parts().collect();
        let s = &doc.spec;
        let what = format!(
            "docs/observation.md, the table for action_mode {:?}, attitude {:?}, horizons {:?}, history {} x {}, integral tau {}",
            s.action_mode, s.attitude, s.horizons, s.history_steps, s.history_stride, s.integral_tau
        );
        assert_eq!(doc.rows.len(), parts.len(), "{what}: one row per part");
        let mut index = 0;
        for ((first, last, names), part) in doc.rows.iter().zip(&parts) {
            assert_eq!(names, &part.names(), "{what}: the names of {part:?}");
            assert_eq!((*first, *last), (index, index + part.width() - 1), "{what}: the indices of {part:?}");
            index += part.width();
        }
        assert_eq!(doc.stated_len, Some(layout.len()), "{what}: D");
        let listed: Vec<String> = doc.rows.iter().flat_map(|r| r.2.clone()).collect();
        assert_eq!(listed, layout.names(), "{what}");
        // "rot_*, last_action_* and past<n>_action_* lie in [-1, 1]; every other element is
        // unbounded."
        let space = layout.space();
        for (i, name) in space.names.iter().enumerate() {
            let past_action = name.starts_with("past") && name.contains("_action_");
            let bounded = name.starts_with("rot_") || name.starts_with("last_action_") || past_action;
            let expected = if bounded { (-1.0, 1.0) } else { (f32::NEG_INFINITY, f32::INFINITY) };
            assert_eq!((space.low[i], space.high[i]), expected, "{what}: the bounds of {name}");
        }
    }
}

#[test]
fn the_document_covers_the_default_and_the_6d_ctbr_layouts() {
    let docs = documented();
    assert_eq!(docs[0].spec, EnvSpec::default(), "the first table is the defaults'");
    assert!(
        docs.iter().any(|d| d.spec.attitude == AttitudeRepr::SixD && d.spec.action_mode == ActionMode::Ctbr),
        "a table for six_d with ctbr"
    );
    assert!(
        docs.iter().any(|d| d.spec.history_steps > 0 && d.spec.history_stride > 1 && d.spec.integral_tau > 0.0),
        "a table for the memory parts: history with a stride, and the integral"
    );
    // The text says `none` has the layout of `ctbr`.
    for d in &docs {
        if d.spec.action_mode == ActionMode::Ctbr {
            let none = EnvSpec { action_mode: ActionMode::None, ..d.spec.clone() };
            assert_eq!(ObsLayout::new(&none).names(), ObsLayout::new(&d.spec).names());
        }
    }
}

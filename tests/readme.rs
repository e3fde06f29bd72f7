//! The documentation's copy of the parameter table is the table itself.

#[test]
fn docs_parameter_table_is_current() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/parameters.md"))
            .expect("docs/parameters.md");
    let begin = "<!-- params:begin -->\n";
    let end = "<!-- params:end -->";
    let start = readme.find(begin).expect("params:begin marker") + begin.len();
    let stop = readme[start..].find(end).expect("params:end marker") + start;
    let expected = backstep::params::markdown_table();
    assert!(
        readme[start..stop] == expected,
        "docs/parameters.md is stale: regenerate it with `backstep params` \
         between the markers"
    );
}

/// `params/default.parm` is the table's defaults written out: loading it
/// changes nothing, and it names every control gain it documents.
#[test]
fn default_parm_is_the_table_defaults() {
    use backstep::params::ParamSet;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("params/default.parm");
    let loaded = ParamSet::load_parm(&path).expect("params/default.parm loads");
    assert_eq!(
        loaded,
        ParamSet::defaults(),
        "default.parm and the table disagree"
    );
    let text = std::fs::read_to_string(&path).unwrap();
    for gain in [
        "BS_C_ALPHA",
        "BS_C_BETA",
        "BS_C_PS",
        "BS_KAPPA",
        "OBS_EPS",
        "LOOP_HZ",
    ] {
        assert!(text.contains(gain), "default.parm does not state {gain}");
    }
}

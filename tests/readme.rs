//! The README's copy of the parameter table is the table itself.

#[test]
fn readme_parameter_table_is_current() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .expect("README.md");
    let begin = "<!-- params:begin -->\n";
    let end = "<!-- params:end -->";
    let start = readme.find(begin).expect("params:begin marker") + begin.len();
    let stop = readme[start..].find(end).expect("params:end marker") + start;
    let expected = backstep::params::markdown_table();
    assert!(
        readme[start..stop] == expected,
        "README parameter table is stale: regenerate it with `backstep params` \
         between the markers"
    );
}

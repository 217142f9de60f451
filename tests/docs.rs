//! The docs hold together: every relative link in the README and in `docs/` names a file (or a
//! folder) of the checkout, and every page of `docs/` is reachable from the README.

mod support;

use std::path::PathBuf;

use support::root;

/// The Markdown files the checks cover: the README and every page of `docs/`.
fn pages() -> Vec<PathBuf> {
    let mut pages = vec![root().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .expect("docs/ exists")
        .map(|e| e.expect("a docs/ entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    pages.extend(docs);
    pages
}

/// The targets of the inline links `[text](target)` of a Markdown text, outside code.
fn link_targets(text: &str) -> Vec<String> {
    let mut targets = Vec::new();
    let mut in_fence = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_fence = !in_fence;
            continue;
        }
        if in_fence {
            continue;
        }
        // Inline code spans are not links.
        let line: String = line.split('`').step_by(2).collect::<Vec<_>>().join(" ");
        let mut rest = line.as_str();
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let Some(end) = after.find(')') else { break };
            targets.push(after[..end].to_string());
            rest = &after[end..];
        }
    }
    targets
}

/// Whether a target is a relative path (not a web address, not a bare anchor).
fn is_relative(target: &str) -> bool {
    !(target.contains("://") || target.starts_with('#') || target.starts_with("mailto:"))
}

#[test]
fn every_relative_link_in_the_readme_and_docs_resolves() {
    let mut broken = Vec::new();
    let mut checked = 0;
    for page in pages() {
        let text = std::fs::read_to_string(&page).expect("a page reads");
        let dir = page.parent().expect("a page has a folder");
        for target in link_targets(&text).into_iter().filter(|t| is_relative(t)) {
            let path = target.split('#').next().unwrap_or_default();
            checked += 1;
            if !dir.join(path).exists() {
                broken.push(format!("{}: {target}", page.display()));
            }
        }
    }
    assert!(
        checked > 20,
        "only {checked} links found: the link parser is off"
    );
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

#[test]
fn every_docs_page_is_linked_from_the_readme() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md reads");
    let linked: Vec<String> = link_targets(&readme);
    let missing: Vec<String> = pages()
        .into_iter()
        .skip(1)
        .filter_map(|p| {
            let name = format!("docs/{}", p.file_name()?.to_string_lossy());
            (!linked.iter().any(|l| l == &name)).then_some(name)
        })
        .collect();
    assert!(
        missing.is_empty(),
        "docs pages the README does not link: {missing:?}"
    );
}

#[test]
fn the_readme_stays_short() {
    let lines = std::fs::read_to_string(root().join("README.md"))
        .expect("README.md reads")
        .lines()
        .count();
    assert!(
        lines <= 300,
        "README.md has {lines} lines; move the rest into docs/"
    );
}

#[test]
fn the_link_parser_finds_links_and_skips_code() {
    let text = "see [a](docs/a.md) and `[b](not.md)`\n```\n[c](no.md)\n```\n[d](https://x.org)";
    assert_eq!(link_targets(text), ["docs/a.md", "https://x.org"]);
    assert!(!is_relative("https://x.org") && is_relative("docs/a.md"));
}

#[test]
fn the_controller_parameter_table_in_the_docs_is_the_code_s() {
    let page = std::fs::read_to_string(root().join("docs/controllers.md")).expect("reads");
    let (start, end) = ("<!-- params -->\n", "<!-- /params -->");
    let from = page
        .find(start)
        .expect("docs/controllers.md has <!-- params -->")
        + start.len();
    let to = page
        .find(end)
        .expect("docs/controllers.md has <!-- /params -->");
    assert_eq!(
        &page[from..to],
        emsus_types::scenario::params::markdown(),
        "docs/controllers.md's parameter table differs from the code's: paste \
         emsus_types::scenario::params::markdown() between its markers"
    );
}

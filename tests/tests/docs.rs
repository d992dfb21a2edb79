//! The guides name real files: every repository path README.md and docs/README.md name (in
//! backticks or as a link target) exists, from the repository's root or from the guide's folder.

use std::path::Path;

const TOP: [&str; 11] = [
    "actor/",
    "assets/",
    "common/",
    "configs/",
    "docs/",
    "launcher/",
    "learner/",
    "python/",
    "scripts/",
    "tests/",
    "tools/",
];

/// The repository paths a markdown file names: backticked spans and link targets that start at a
/// top-level folder (or are BENCHMARKS.md / README.md), without placeholders such as `<W>` or `DIR`.
fn named_paths(text: &str) -> Vec<String> {
    let mut spans: Vec<&str> = text.split('`').skip(1).step_by(2).collect();
    spans.extend(text.split("](").skip(1).filter_map(|s| s.split(')').next()));
    let mut out = Vec::new();
    for span in spans {
        for word in span.split_whitespace() {
            let w = word.trim_matches(|c: char| ",;:()[]'\"".contains(c)).trim_end_matches('.');
            let w = w.split('#').next().unwrap_or("");
            let w = w.trim_start_matches("../");
            let repo_path = TOP.iter().any(|t| w.starts_with(t))
                || ["evidence/", "bench/", "runs/", "tensorboard/"].iter().any(|t| w.starts_with(t))
                || w.ends_with(".md");
            let placeholder =
                w.contains(['<', '*', '{', '$']) || w.chars().any(|c| c.is_ascii_uppercase() && w.contains("DIR"));
            if repo_path && !placeholder {
                out.push(w.to_string());
            }
        }
    }
    out.sort();
    out.dedup();
    out
}

#[test]
fn every_path_the_guides_name_exists() {
    let root = integration_tests::repo_root();
    for guide in ["README.md", "docs/README.md"] {
        let text = std::fs::read_to_string(root.join(guide)).unwrap();
        let base = Path::new(guide).parent().unwrap();
        let names = named_paths(&text);
        assert!(names.len() >= 10, "{guide}: only {} paths found", names.len());
        // A folder of the guide's own folder (`bench/` in docs/), or of launcher/src (README's
        // layout names launcher's module folders by their own names).
        let found =
            |n: &str| [root.clone(), root.join(base), root.join("launcher/src")].iter().any(|d| d.join(n).exists());
        // What a run writes (`runs/quickstart/report.md`) is not in the repository.
        let output = |n: &str| guide == "README.md" && n.starts_with("runs/");
        let missing: Vec<&String> = names.iter().filter(|n| !found(n) && !output(n)).collect();
        assert!(missing.is_empty(), "{guide} names paths that do not exist: {missing:?}");
    }
}

/// docs/README.md has a line for every folder of docs/ and of docs/evidence/.
#[test]
fn the_docs_index_names_every_folder() {
    let root = integration_tests::repo_root();
    let index = std::fs::read_to_string(root.join("docs/README.md")).unwrap();
    let mut unnamed = Vec::new();
    for (folder, prefix) in [("docs", ""), ("docs/evidence", "evidence/")] {
        for entry in std::fs::read_dir(root.join(folder)).unwrap() {
            let entry = entry.unwrap();
            if entry.file_type().unwrap().is_dir() {
                let name = format!("{}/", entry.file_name().to_string_lossy());
                let named = index.contains(&format!("`{name}`"))
                    || index.contains(&format!("[{name}]"))
                    || index.contains(&format!("({prefix}{name}"));
                if !named {
                    unnamed.push(format!("{folder}/{name}"));
                }
            }
        }
    }
    unnamed.sort();
    assert!(unnamed.is_empty(), "docs/README.md has no line for {unnamed:?}");
}

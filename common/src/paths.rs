//! Input paths as a run directory records them: relative to the directory, so that a pipeline
//! directory copied or moved elsewhere still names its own stages. The arithmetic is lexical
//! (`a/b/../c` is `a/c`), as the pipeline builds its paths: a stage linked into a pipeline
//! directory is seen through the link.

use std::path::{Component, Path, PathBuf};

/// `path` with `.` dropped and each `..` taking away the component before it (kept where there
/// is none: a relative path may climb above its start; at the root it is dropped).
pub fn lexical(path: &Path) -> PathBuf {
    let mut out: Vec<Component> = Vec::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => match out.last() {
                Some(Component::Normal(_)) => {
                    out.pop();
                }
                Some(Component::RootDir | Component::Prefix(_)) => {}
                _ => out.push(c),
            },
            c => out.push(c),
        }
    }
    if out.is_empty() { PathBuf::from(".") } else { out.iter().collect() }
}

/// `path` made absolute against the working directory, then `lexical`.
pub fn absolute(path: &Path) -> PathBuf {
    if path.as_os_str().is_empty() {
        return PathBuf::new();
    }
    lexical(&std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf()))
}

/// `path` as seen from the directory `base` (`../diayn/checkpoint.ckpt`), where the two share a
/// first component below the root; otherwise `path` as it is (it lies elsewhere on the machine).
pub fn relative_to(path: &Path, base: &Path) -> PathBuf {
    if path.as_os_str().is_empty() {
        return PathBuf::new();
    }
    let base = if base.as_os_str().is_empty() { Path::new(".") } else { base };
    let (to, from) = (absolute(path), absolute(base));
    let (to, from): (Vec<_>, Vec<_>) = (to.components().collect(), from.components().collect());
    let shared = to.iter().zip(&from).take_while(|(a, b)| a == b).count();
    if shared < 2 {
        return path.to_path_buf();
    }
    let up = std::iter::repeat_n(Component::ParentDir, from.len() - shared);
    let rest: PathBuf = up.chain(to[shared..].iter().copied()).collect();
    if rest.as_os_str().is_empty() { PathBuf::from(".") } else { rest }
}

/// A path recorded relative to `base` (`relative_to`), read back: `base` joined with it,
/// `lexical`; an absolute or empty one as it is.
pub fn resolve_from(path: &Path, base: &Path) -> PathBuf {
    if path.is_absolute() || path.as_os_str().is_empty() { path.to_path_buf() } else { lexical(&base.join(path)) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lexical_takes_dots_away() {
        assert_eq!(lexical(Path::new("out/seed0/retrain/../diayn/./c.ckpt")), Path::new("out/seed0/diayn/c.ckpt"));
        assert_eq!(lexical(Path::new("retrain/../../diayn")), Path::new("../diayn"));
        assert_eq!(lexical(Path::new("/../a")), Path::new("/a"));
        assert_eq!(lexical(Path::new("a/..")), Path::new("."));
    }

    #[test]
    fn relative_and_back_is_the_same_file() {
        let cases = [
            ("/r/p/seed0/diayn/checkpoint.ckpt", "/r/p/seed0/retrain", "../diayn/checkpoint.ckpt"),
            ("/r/p/seed0/diayn/checkpoint.ckpt", "/r/p/seed0/herf_diayn/run+8", "../../diayn/checkpoint.ckpt"),
            ("/r/p/seed0/retrain/x", "/r/p/seed0/retrain", "x"),
            ("/elsewhere/c.ckpt", "/r/p/seed0/retrain", "/elsewhere/c.ckpt"),
            ("out/seed1/distill/student_w20.ckpt", "out/seed1/curriculum", "../distill/student_w20.ckpt"),
        ];
        for (path, base, want) in cases {
            let got = relative_to(Path::new(path), Path::new(base));
            assert_eq!(got, Path::new(want), "{path} from {base}");
            assert_eq!(absolute(&resolve_from(&got, Path::new(base))), absolute(Path::new(path)));
        }
        // A relative input and an absolute base (or the reverse) meet in the working directory.
        let cwd = std::env::current_dir().unwrap();
        assert_eq!(
            relative_to(Path::new("out/seed0/diayn/c"), &cwd.join("out/seed0/retrain")),
            Path::new("../diayn/c")
        );
        assert_eq!(relative_to(Path::new(""), Path::new("/r")), Path::new(""));
        assert_eq!(relative_to(&cwd.join("a/c"), Path::new("")), Path::new("a/c"));
        assert_eq!(resolve_from(Path::new("/abs/c"), Path::new("/r")), Path::new("/abs/c"));
    }
}

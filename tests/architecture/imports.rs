//! The import graph of a crate's source files: which file names an item of which other file
//! (`use` trees and inline `crate::`/`super::`/`self::` paths, test modules left out), and
//! its strongly connected components — an import loop is a component of more than one file.
//!
//! A file depends on the file that *defines* what it names: a path resolves to the file of
//! its longest prefix that is a module, and on through that file's `use` of the next name
//! (so `crate::Sample`, re-exported by `lib.rs`, leads to the file that defines `Sample`). A
//! re-export (`pub use`) is a module's public face, not a use: it makes no edge of its own.
//!
//! A scanner, not a parser: comments, strings and char literals are blanked, then paths are
//! read token by token. A module's file is `a/b.rs` or `a/b/mod.rs`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A crate's files, by module path (`[]` is the root), and the edges between them.
#[derive(Debug)]
pub struct ImportGraph {
    /// Module path → file, relative to the crate's `src/`.
    pub files: BTreeMap<Vec<String>, PathBuf>,
    /// File → the files it imports from (never itself).
    pub edges: BTreeMap<PathBuf, BTreeSet<PathBuf>>,
}

impl ImportGraph {
    /// The graph of the crate whose root file is `src/<root>` (e.g. `lib.rs`).
    pub fn of_crate(src: &Path, root: &str) -> Self {
        let mut files = BTreeMap::new();
        collect(src, src, root, &mut files);
        // Every file's named paths, made absolute.
        let mut named: BTreeMap<PathBuf, Vec<(Named, Vec<String>)>> = BTreeMap::new();
        for (module, file) in &files {
            let text = std::fs::read_to_string(src.join(file)).expect("a source file");
            let tokens = tokens(&without_tests(&blank_comments_and_literals(&text)));
            let children = child_modules(&tokens);
            let list = paths(&tokens)
                .into_iter()
                .filter_map(|n| {
                    let absolute = absolute(module, &children, &n.segments)?;
                    Some((n, absolute))
                })
                .collect();
            named.insert(file.clone(), list);
        }
        let mut edges = BTreeMap::new();
        for file in files.values() {
            let mut targets = BTreeSet::new();
            for (n, absolute) in &named[file] {
                if n.reexport {
                    continue;
                }
                if let Some(target) = defining_file(&files, &named, absolute, 0)
                    && target != *file
                {
                    targets.insert(target);
                }
            }
            edges.insert(file.clone(), targets);
        }
        Self { files, edges }
    }

    /// Every strongly connected component of more than one file (an import loop), each
    /// sorted, in a stable order.
    pub fn loops(&self) -> Vec<Vec<PathBuf>> {
        let nodes: Vec<&PathBuf> = self.edges.keys().collect();
        let index_of: BTreeMap<&PathBuf, usize> =
            nodes.iter().enumerate().map(|(i, n)| (*n, i)).collect();
        let successors: Vec<Vec<usize>> = nodes
            .iter()
            .map(|n| self.edges[*n].iter().map(|t| index_of[t]).collect())
            .collect();
        let mut components: Vec<Vec<PathBuf>> = tarjan(&successors)
            .into_iter()
            .filter(|c| c.len() > 1)
            .map(|c| {
                let mut files: Vec<PathBuf> = c.into_iter().map(|i| nodes[i].clone()).collect();
                files.sort();
                files
            })
            .collect();
        components.sort();
        components
    }
}

/// Every `.rs` file under `dir`, keyed by its module path (a crate's root is `root`; other
/// `main.rs`/`lib.rs` under `src/bin` and the like are not modules of this crate).
fn collect(src: &Path, dir: &Path, root: &str, files: &mut BTreeMap<Vec<String>, PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .expect("a source folder")
        .map(|e| e.expect("a folder entry").path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            collect(src, &path, root, files);
            continue;
        }
        if path.extension().is_none_or(|e| e != "rs") {
            continue;
        }
        let relative = path.strip_prefix(src).unwrap().to_path_buf();
        let mut module: Vec<String> = relative
            .with_extension("")
            .components()
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect();
        if module.last().is_some_and(|l| l == "mod") {
            module.pop();
        }
        if relative == Path::new(root) {
            module.clear();
        } else if module.len() == 1 && (module[0] == "main" || module[0] == "lib") {
            continue;
        }
        files.insert(module, relative);
    }
}

/// The text with comments, string and char literals replaced by spaces (line breaks kept).
fn blank_comments_and_literals(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let blank = |c: char| if c == '\n' { '\n' } else { ' ' };
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < chars.len() {
                if chars[i] == '/' && chars.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(chars[i]));
                    i += 1;
                }
            }
        } else if c == 'r' && (next == Some('#') || next == Some('"')) && !ident_before(&chars, i) {
            // A raw string: r"…", r#"…"#.
            let mut j = i + 1;
            let mut hashes = 0;
            while chars.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if chars.get(j) != Some(&'"') {
                out.push(c);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= chars.len() {
                    break;
                }
                if chars[j] == '"' && (0..hashes).all(|h| chars.get(j + 1 + h) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            for &c in &chars[i..j.min(chars.len())] {
                out.push(blank(c));
            }
            i = j;
        } else if c == '"' {
            out.push(' ');
            i += 1;
            while i < chars.len() && chars[i] != '"' {
                if chars[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if i < chars.len() {
                    out.push(blank(chars[i]));
                    i += 1;
                }
            }
            out.push(' ');
            i += 1;
        } else if c == '\'' {
            // A char literal ('x', '\n', '\u{..}'), or a lifetime ('a) left as it is.
            if next == Some('\\') {
                let mut j = i + 2;
                while j < chars.len() && chars[j] != '\'' {
                    j += 1;
                }
                for _ in i..=j.min(chars.len() - 1) {
                    out.push(' ');
                }
                i = j + 1;
            } else if chars.get(i + 2) == Some(&'\'') {
                out.push_str("   ");
                i += 3;
            } else {
                out.push(c);
                i += 1;
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

fn ident_before(chars: &[char], i: usize) -> bool {
    i > 0 && (chars[i - 1].is_alphanumeric() || chars[i - 1] == '_')
}

/// The text up to its first `#[cfg(test)]` module (test modules sit at the end of a file).
fn without_tests(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        if line.trim() == "#[cfg(test)]"
            && lines[i + 1..]
                .iter()
                .find(|l| !l.trim().is_empty() && !l.trim().starts_with("#["))
                .is_some_and(|l| l.trim_start().starts_with("mod "))
        {
            return lines[..i].join("\n");
        }
    }
    text.to_owned()
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum Token {
    Ident(String),
    PathSep,
    Punct(char),
}

fn tokens(text: &str) -> Vec<Token> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            out.push(Token::Ident(chars[start..i].iter().collect()));
        } else if c == ':' && chars.get(i + 1) == Some(&':') {
            out.push(Token::PathSep);
            i += 2;
        } else if c.is_whitespace() || c.is_ascii_digit() {
            i += 1;
        } else {
            out.push(Token::Punct(c));
            i += 1;
        }
    }
    out
}

/// The modules a file declares (`mod x;`, `pub mod x;`): `use x::…` is relative to them.
fn child_modules(tokens: &[Token]) -> BTreeSet<String> {
    tokens
        .windows(3)
        .filter_map(|w| match w {
            [Token::Ident(m), Token::Ident(name), Token::Punct(';')] if m == "mod" => {
                Some(name.clone())
            }
            _ => None,
        })
        .collect()
}

/// A path a file names.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Named {
    segments: Vec<String>,
    /// The name it is known by in the file (a `use` leaf's last segment or alias).
    name: Option<String>,
    /// Part of a `pub use` (a re-export).
    reexport: bool,
}

/// Every path a file names: each leaf of its `use` trees, and every inline path that starts
/// at `crate`, `super` or `self`.
fn paths(tokens: &[Token]) -> Vec<Named> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < tokens.len() {
        match &tokens[i] {
            Token::Ident(kw) if kw == "use" => {
                let reexport = is_pub(&tokens[..i]);
                let mut leaves = Vec::new();
                let mut j = i + 1;
                use_tree(tokens, &mut j, Vec::new(), &mut leaves);
                out.extend(leaves.into_iter().map(|(segments, name)| Named {
                    segments,
                    name,
                    reexport,
                }));
                i = j;
            }
            Token::Ident(first)
                if matches!(first.as_str(), "crate" | "super" | "self")
                    && tokens.get(i + 1) == Some(&Token::PathSep)
                    && !(i > 0 && tokens[i - 1] == Token::PathSep) =>
            {
                let mut path = vec![first.clone()];
                let mut j = i + 1;
                while tokens.get(j) == Some(&Token::PathSep) {
                    match tokens.get(j + 1) {
                        Some(Token::Ident(s)) => {
                            path.push(s.clone());
                            j += 2;
                        }
                        _ => break,
                    }
                }
                out.push(Named {
                    segments: path,
                    name: None,
                    reexport: false,
                });
                i = j;
            }
            _ => i += 1,
        }
    }
    out
}

/// The tokens before a `use` end in `pub` or `pub(…)`.
fn is_pub(before: &[Token]) -> bool {
    match before.last() {
        Some(Token::Ident(p)) => p == "pub",
        Some(Token::Punct(')')) => before
            .iter()
            .rposition(|t| *t == Token::Punct('('))
            .is_some_and(|open| open > 0 && before[open - 1] == Token::Ident("pub".into())),
        _ => false,
    }
}

/// Reads one use tree at `*i` (after `use` or inside braces) into `out`, each leaf with the
/// name it binds (`None` for a glob).
fn use_tree(
    tokens: &[Token],
    i: &mut usize,
    mut prefix: Vec<String>,
    out: &mut Vec<(Vec<String>, Option<String>)>,
) {
    loop {
        match tokens.get(*i) {
            Some(Token::Ident(s)) if s == "as" => {
                let alias = match tokens.get(*i + 1) {
                    Some(Token::Ident(a)) => Some(a.clone()),
                    _ => None,
                };
                *i += 2;
                out.push((prefix, alias));
                return;
            }
            Some(Token::Ident(s)) => {
                if s != "self" || prefix.is_empty() {
                    prefix.push(s.clone());
                }
                *i += 1;
            }
            Some(Token::PathSep) => *i += 1,
            Some(Token::Punct('{')) => {
                *i += 1;
                while !matches!(tokens.get(*i), Some(Token::Punct('}')) | None) {
                    use_tree(tokens, i, prefix.clone(), out);
                    if tokens.get(*i) == Some(&Token::Punct(',')) {
                        *i += 1;
                    }
                }
                *i += 1;
                return;
            }
            Some(Token::Punct('*')) => {
                *i += 1;
                out.push((prefix, None));
                return;
            }
            _ => {
                if !prefix.is_empty() {
                    let name = prefix.last().cloned();
                    out.push((prefix, name));
                }
                return;
            }
        }
    }
}

/// `path` from the module `module` as an absolute module path; `None` for other crates.
fn absolute(
    module: &[String],
    children: &BTreeSet<String>,
    path: &[String],
) -> Option<Vec<String>> {
    let mut segments = path.iter();
    let mut base: Vec<String> = match segments.next()?.as_str() {
        "crate" => Vec::new(),
        "self" => module.to_vec(),
        "super" => module[..module.len().checked_sub(1)?].to_vec(),
        child if children.contains(child) => {
            let mut m = module.to_vec();
            m.push(child.to_owned());
            m
        }
        _ => return None,
    };
    let mut rest = segments.peekable();
    while rest.peek().is_some_and(|s| s.as_str() == "super") {
        rest.next();
        base.pop()?;
    }
    base.extend(rest.cloned());
    Some(base)
}

/// The file that defines what `path` names: the file of its longest prefix that is a module,
/// or, where that file `use`s the next name, whatever that use names (re-exports followed
/// up to a depth of 8).
fn defining_file(
    files: &BTreeMap<Vec<String>, PathBuf>,
    named: &BTreeMap<PathBuf, Vec<(Named, Vec<String>)>>,
    path: &[String],
    depth: u32,
) -> Option<PathBuf> {
    let n = (0..=path.len())
        .rev()
        .find(|n| files.contains_key(&path[..*n]))?;
    let file = &files[&path[..n]];
    if n < path.len() && depth < 8 {
        let item = &path[n];
        if let Some((_, target)) = named[file]
            .iter()
            .find(|(u, _)| u.name.as_deref() == Some(item.as_str()))
        {
            let mut followed = target.clone();
            followed.extend(path[n + 1..].iter().cloned());
            if let Some(defining) = defining_file(files, named, &followed, depth + 1) {
                return Some(defining);
            }
        }
    }
    Some(file.clone())
}

/// Tarjan's strongly connected components (iterative).
fn tarjan(successors: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let n = successors.len();
    let mut index = vec![usize::MAX; n];
    let mut low = vec![0; n];
    let mut on_stack = vec![false; n];
    let mut stack = Vec::new();
    let mut components = Vec::new();
    let mut next = 0;
    for start in 0..n {
        if index[start] != usize::MAX {
            continue;
        }
        let mut work = vec![(start, 0)];
        while let Some(&mut (v, ref mut child)) = work.last_mut() {
            if *child == 0 {
                index[v] = next;
                low[v] = next;
                next += 1;
                stack.push(v);
                on_stack[v] = true;
            }
            if let Some(&w) = successors[v].get(*child) {
                *child += 1;
                if index[w] == usize::MAX {
                    work.push((w, 0));
                } else if on_stack[w] {
                    low[v] = low[v].min(index[w]);
                }
                continue;
            }
            work.pop();
            if let Some(&(parent, _)) = work.last() {
                low[parent] = low[parent].min(low[v]);
            }
            if low[v] == index[v] {
                let mut component = Vec::new();
                while let Some(w) = stack.pop() {
                    on_stack[w] = false;
                    component.push(w);
                    if w == v {
                        break;
                    }
                }
                components.push(component);
            }
        }
    }
    components
}

#[cfg(test)]
mod tests {
    use super::*;

    fn segments(named: Vec<Named>) -> Vec<Vec<String>> {
        named.into_iter().map(|n| n.segments).collect()
    }

    #[test]
    fn use_trees_expand_to_every_leaf() {
        let t = tokens("use crate::a::{b::C, self, d::{E, F as G}}; pub(crate) use super::*;");
        let named = paths(&t);
        assert_eq!(
            named.iter().map(|n| n.name.clone()).collect::<Vec<_>>(),
            vec![
                Some("C".to_owned()),
                Some("a".into()),
                Some("E".into()),
                Some("G".into()),
                None
            ]
        );
        assert_eq!(
            named.iter().map(|n| n.reexport).collect::<Vec<_>>(),
            vec![false, false, false, false, true]
        );
        assert_eq!(
            segments(named),
            vec![
                vec!["crate", "a", "b", "C"],
                vec!["crate", "a"],
                vec!["crate", "a", "d", "E"],
                vec!["crate", "a", "d", "F"],
                vec!["super"],
            ]
            .into_iter()
            .map(|p| p.into_iter().map(String::from).collect::<Vec<_>>())
            .collect::<Vec<_>>()
        );
    }

    #[test]
    fn comments_and_strings_name_nothing() {
        let text = blank_comments_and_literals(
            "// use crate::x;\nlet s = \"crate::y\"; /* crate::z */ let c = '\\''; crate::w::f();",
        );
        assert_eq!(
            segments(paths(&tokens(&text))),
            vec![vec!["crate".to_owned(), "w".into(), "f".into()]]
        );
    }

    #[test]
    fn a_cycle_of_three_is_one_component() {
        let components = tarjan(&[vec![1], vec![2], vec![0], vec![0]]);
        let mut big: Vec<_> = components.into_iter().filter(|c| c.len() > 1).collect();
        assert_eq!(big.len(), 1);
        big[0].sort();
        assert_eq!(big[0], vec![0, 1, 2]);
    }
}

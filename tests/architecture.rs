//! The house's rules (docs/architecture.md), checked on the source text.
//!
//! - "Dependencies between modules": no module imports one that imports it back, at
//!   file-module granularity, test modules aside. The file-level graph has an edge A -> B when
//!   A names an item path that resolves into B's file: `use` trees (grouped, multi-line,
//!   `self`/`super`/`crate` relative, or starting at a child module or an earlier import),
//!   inline `crate::`, `super::`, `self::` paths (and `hfta::` from the binary). A path resolves
//!   to the longest prefix that is a module file (`src/a/b.rs`, `src/a/b/mod.rs`); an item
//!   defined (or re-exported) in a `mod.rs` resolves to that `mod.rs`. `mod child;` is no edge;
//!   `pub use child::X` is an edge parent -> child. Comments, string and char literals and
//!   `#[cfg(test)]` items are left out.
//! - Size: no file under `src/` over 600 lines (the kernel twins aside), no `src/cli/*.rs` over
//!   300.
//!
//! The checker is line- and token-based and conservative: it does not expand macros, follow
//! `#[path]` attributes or resolve glob imports beyond the module they name.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::path::Path;

/// The kernel twins, allowed past the 600-line limit (they mirror the WGSL function by function).
const LONG_FILE_EXEMPT: [&str; 2] = ["src/rollout/cpu/reference.rs", "src/rollout/cpu/lanes.rs"];
const MAX_LINES: usize = 600;
const MAX_CLI_LINES: usize = 300;

// ---------------------------------------------------------------------------------------------
// Source text: comments, literals and test items blanked out (newlines kept).

/// The literal opened by `quote` at `c[i]` (escapes skipped) blanked into `out`; returns the
/// index past its closing quote.
fn blank_quoted(c: &[char], i: usize, quote: char, out: &mut String) -> usize {
    let mut j = i + 1;
    while j < c.len() && c[j] != quote {
        j += if c[j] == '\\' { 2 } else { 1 };
    }
    let end = (j + 1).min(c.len());
    for &x in &c[i..end] {
        out.push(if x == '\n' { '\n' } else { ' ' });
    }
    end
}

/// `src` with comments, doc comments, string/char literals blanked to spaces; newlines stay so
/// line numbers survive. Lifetimes (`'a`) are kept.
fn strip_comments_and_literals(src: &str) -> String {
    let c: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let blank = |out: &mut String, ch: char| out.push(if ch == '\n' { '\n' } else { ' ' });
    let mut i = 0;
    while i < c.len() {
        let ch = c[i];
        let next = c.get(i + 1).copied();
        // Line comment (also `///`, `//!`).
        if ch == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                blank(&mut out, c[i]);
                i += 1;
            }
            continue;
        }
        // Block comment, nested.
        if ch == '/' && next == Some('*') {
            let mut depth = 0usize;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    blank(&mut out, c[i]);
                    blank(&mut out, c[i + 1]);
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    blank(&mut out, c[i]);
                    blank(&mut out, c[i + 1]);
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    blank(&mut out, c[i]);
                    i += 1;
                }
            }
            continue;
        }
        let prev_ident = i > 0 && (c[i - 1].is_alphanumeric() || c[i - 1] == '_');
        // Raw strings: r"..", r#".."#, br#".."#.
        if !prev_ident && (ch == 'r' || (ch == 'b' && next == Some('r'))) {
            let mut j = if ch == 'b' { i + 2 } else { i + 1 };
            let mut hashes = 0;
            while c.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if c.get(j) == Some(&'"') {
                j += 1;
                loop {
                    if j >= c.len() {
                        break;
                    }
                    if c[j] == '"' && (0..hashes).all(|h| c.get(j + 1 + h) == Some(&'#')) {
                        j += 1 + hashes;
                        break;
                    }
                    j += 1;
                }
                for &x in &c[i..j.min(c.len())] {
                    blank(&mut out, x);
                }
                i = j;
                continue;
            }
        }
        // Strings (and byte strings b"..", c"..").
        if ch == '"' {
            i = blank_quoted(&c, i, '"', &mut out);
            continue;
        }
        // Char literals ('x', '\n', '\u{..}', b'x'); a lifetime ('a) is left alone.
        if ch == '\'' {
            let is_char = match (next, c.get(i + 2)) {
                (Some('\\'), _) => true,
                (Some(_), Some('\'')) => true,
                _ => false,
            };
            if is_char {
                i = blank_quoted(&c, i, '\'', &mut out);
                continue;
            }
        }
        out.push(ch);
        i += 1;
    }
    out
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Ident(String),
    /// `::`
    Path,
    Punct(char),
}

/// Tokens with their 1-based line numbers (identifiers, `::`, single punctuation).
fn tokenize(clean: &str) -> Vec<(Tok, usize)> {
    let c: Vec<char> = clean.chars().collect();
    let mut toks = Vec::new();
    let mut line = 1;
    let mut i = 0;
    while i < c.len() {
        let ch = c[i];
        if ch == '\n' {
            line += 1;
            i += 1;
        } else if ch.is_whitespace() {
            i += 1;
        } else if ch.is_alphabetic() || ch == '_' {
            let start = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            let mut s: String = c[start..i].iter().collect();
            // Raw identifiers: r#type.
            if s == "r" && c.get(i) == Some(&'#') && c.get(i + 1).is_some_and(|x| x.is_alphabetic())
            {
                i += 1;
                let st = i;
                while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                    i += 1;
                }
                s = c[st..i].iter().collect();
            }
            toks.push((Tok::Ident(s), line));
        } else if ch.is_ascii_digit() {
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_' || c[i] == '.') {
                // `1..2`: stop before a range.
                if c[i] == '.' && c.get(i + 1) == Some(&'.') {
                    break;
                }
                i += 1;
            }
        } else if ch == ':' && c.get(i + 1) == Some(&':') {
            toks.push((Tok::Path, line));
            i += 2;
        } else {
            toks.push((Tok::Punct(ch), line));
            i += 1;
        }
    }
    toks
}

/// Drop items carrying `#[cfg(test)]` (the test modules and their helpers): from the attribute
/// to the item's end (its `;` or the brace closing its body; the file's end if unbalanced).
fn drop_test_items(toks: Vec<(Tok, usize)>) -> Vec<(Tok, usize)> {
    let is = |t: &Tok, s: &str| matches!(t, Tok::Ident(x) if x == s);
    let p = |t: &Tok, ch: char| *t == Tok::Punct(ch);
    let mut out = Vec::with_capacity(toks.len());
    let mut i = 0;
    while i < toks.len() {
        // #[cfg(test)]
        let attr = i + 6 < toks.len()
            && p(&toks[i].0, '#')
            && p(&toks[i + 1].0, '[')
            && is(&toks[i + 2].0, "cfg")
            && p(&toks[i + 3].0, '(')
            && is(&toks[i + 4].0, "test")
            && p(&toks[i + 5].0, ')')
            && p(&toks[i + 6].0, ']');
        if !attr {
            out.push(toks[i].clone());
            i += 1;
            continue;
        }
        i += 7;
        // Further attributes on the same item.
        while i + 1 < toks.len() && p(&toks[i].0, '#') && p(&toks[i + 1].0, '[') {
            let mut depth = 0;
            while i < toks.len() {
                match toks[i].0 {
                    Tok::Punct('[') => depth += 1,
                    Tok::Punct(']') => {
                        depth -= 1;
                        if depth == 0 {
                            i += 1;
                            break;
                        }
                    }
                    _ => {}
                }
                i += 1;
            }
        }
        // The item: up to `;` at depth 0, or the `}` closing its first `{`.
        let mut depth = 0i32;
        while i < toks.len() {
            match toks[i].0 {
                Tok::Punct('(') | Tok::Punct('[') | Tok::Punct('{') => depth += 1,
                Tok::Punct(')') | Tok::Punct(']') => depth -= 1,
                Tok::Punct('}') => {
                    depth -= 1;
                    if depth == 0 {
                        i += 1;
                        break;
                    }
                }
                Tok::Punct(';') if depth == 0 => {
                    i += 1;
                    break;
                }
                _ => {}
            }
            i += 1;
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Module files and path resolution.

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Crate {
    Lib,
    Bin,
}

/// One source file: its crate and module path.
struct ModFile {
    krate: Crate,
    module: Vec<String>,
}

/// `src/a/b.rs` -> (Lib, [a, b]); `src/a/mod.rs` -> (Lib, [a]); `src/lib.rs` -> (Lib, []);
/// `src/main.rs` -> (Bin, []); `src/cli/x.rs` -> (Bin, [cli, x]).
fn module_of(path: &str) -> Option<ModFile> {
    let rel = path.strip_prefix("src/")?.strip_suffix(".rs")?;
    let mut segs: Vec<String> = rel.split('/').map(str::to_string).collect();
    match segs.as_slice() {
        [one] if one == "lib" => {
            return Some(ModFile {
                krate: Crate::Lib,
                module: vec![],
            });
        }
        [one] if one == "main" => {
            return Some(ModFile {
                krate: Crate::Bin,
                module: vec![],
            });
        }
        _ => {}
    }
    if segs.last().map(String::as_str) == Some("mod") {
        segs.pop();
    }
    // The binary is `src/main.rs` and its `cli` module; `src/bin/` would be crates of their own.
    let krate = if segs.first().map(String::as_str) == Some("cli") {
        Crate::Bin
    } else if segs.first().map(String::as_str) == Some("bin") {
        return None;
    } else {
        Crate::Lib
    };
    Some(ModFile {
        krate,
        module: segs,
    })
}

/// The file a module path of a crate lives in.
type ModIndex = BTreeMap<(Crate, Vec<String>), String>;

/// The longest prefix of `abs` (an absolute path within `krate`) that is a module file.
fn resolve(index: &ModIndex, krate: Crate, abs: &[String]) -> Option<String> {
    (0..=abs.len())
        .rev()
        .find_map(|k| index.get(&(krate, abs[..k].to_vec())).cloned())
}

/// What a use-tree leaf or path head stands for.
#[derive(Clone, Debug)]
enum Target {
    /// An absolute path in one of the two crates.
    Local(Crate, Vec<String>),
    /// Another crate (std, serde...): no edge.
    External,
}

/// Resolve the head of a path (`crate`, `super`, `self`, `hfta`, a child module, an imported
/// name) against `scope` (the module, inline modules included, where the path is written).
fn absolute(
    krate: Crate,
    scope: &[String],
    segs: &[String],
    aliases: &BTreeMap<String, Target>,
    children: &BTreeSet<Vec<String>>,
) -> Target {
    let Some(head) = segs.first() else {
        return Target::External;
    };
    match head.as_str() {
        "crate" => Target::Local(krate, segs[1..].to_vec()),
        "hfta" if krate == Crate::Bin => Target::Local(Crate::Lib, segs[1..].to_vec()),
        "self" | "super" => {
            let mut base = scope.to_vec();
            let mut rest = segs;
            if rest.first().map(String::as_str) == Some("self") {
                rest = &rest[1..];
            }
            while rest.first().map(String::as_str) == Some("super") {
                base.pop();
                rest = &rest[1..];
            }
            base.extend(rest.iter().cloned());
            Target::Local(krate, base)
        }
        _ => {
            if let Some(t) = aliases.get(head) {
                return match t {
                    Target::Local(k, p) => {
                        let mut p = p.clone();
                        p.extend(segs[1..].iter().cloned());
                        Target::Local(*k, p)
                    }
                    Target::External => Target::External,
                };
            }
            let mut child = scope.to_vec();
            child.push(head.clone());
            if children.contains(&child) {
                child.extend(segs[1..].iter().cloned());
                Target::Local(krate, child)
            } else {
                Target::External
            }
        }
    }
}

/// One leaf of a use tree: its full path (as written), the name it binds (None for globs and
/// `_`).
struct UseLeaf {
    segs: Vec<String>,
    binds: Option<String>,
}

/// Parse a use tree from `toks[*i..]` (after `use`, up to and not including `;`).
fn parse_use_tree(toks: &[(Tok, usize)], i: &mut usize, prefix: &[String], out: &mut Vec<UseLeaf>) {
    let mut segs = prefix.to_vec();
    // Leading `::` (extern crate path in 2018+).
    if matches!(toks.get(*i), Some((Tok::Path, _))) && segs.is_empty() {
        *i += 1;
        segs.push("::".to_string());
    }
    loop {
        match toks.get(*i).map(|t| &t.0) {
            Some(Tok::Ident(s)) => {
                segs.push(s.clone());
                *i += 1;
                match toks.get(*i).map(|t| &t.0) {
                    Some(Tok::Path) => {
                        *i += 1;
                        continue;
                    }
                    Some(Tok::Ident(a)) if a == "as" => {
                        *i += 1;
                        let name = match toks.get(*i).map(|t| &t.0) {
                            Some(Tok::Ident(n)) if n != "_" => Some(n.clone()),
                            _ => None,
                        };
                        *i += 1;
                        let mut leaf = segs.clone();
                        if leaf.last().map(String::as_str) == Some("self") {
                            leaf.pop();
                        }
                        out.push(UseLeaf {
                            segs: leaf,
                            binds: name,
                        });
                        return;
                    }
                    _ => {
                        let mut leaf = segs.clone();
                        let mut name = leaf.last().cloned();
                        if leaf.last().map(String::as_str) == Some("self") {
                            leaf.pop();
                            name = leaf.last().cloned();
                        }
                        out.push(UseLeaf {
                            segs: leaf,
                            binds: name,
                        });
                        return;
                    }
                }
            }
            Some(Tok::Punct('*')) => {
                *i += 1;
                out.push(UseLeaf { segs, binds: None });
                return;
            }
            Some(Tok::Punct('{')) => {
                *i += 1;
                loop {
                    match toks.get(*i).map(|t| &t.0) {
                        None => return,
                        Some(Tok::Punct('}')) => {
                            *i += 1;
                            return;
                        }
                        Some(Tok::Punct(',')) => *i += 1,
                        _ => {
                            let before = *i;
                            parse_use_tree(toks, i, &segs, out);
                            if *i == before {
                                *i += 1;
                            }
                        }
                    }
                }
            }
            _ => return,
        }
    }
}

/// An edge's first evidence: the line and the path as written.
#[derive(Clone, Debug)]
struct Evidence {
    line: usize,
    path: String,
}

/// The file-level module graph: `from -> to -> evidence`.
type Graph = BTreeMap<String, BTreeMap<String, Evidence>>;

/// Build the graph over `files` (path relative to the crate root folder, e.g. `src/a.rs`, and
/// text).
fn module_graph(files: &[(String, String)]) -> Graph {
    let mut index = ModIndex::new();
    for (path, _) in files {
        if let Some(m) = module_of(path) {
            index.insert((m.krate, m.module), path.clone());
        }
    }
    let mut graph = Graph::new();
    for (path, text) in files {
        let Some(me) = module_of(path) else { continue };
        graph.entry(path.clone()).or_default();
        let toks = drop_test_items(tokenize(&strip_comments_and_literals(text)));
        // Child modules: module files one level down, and inline `mod x {` blocks.
        let mut children: BTreeSet<Vec<String>> = index
            .keys()
            .filter(|(k, m)| {
                *k == me.krate && m.len() == me.module.len() + 1 && m.starts_with(&me.module)
            })
            .map(|(_, m)| m.clone())
            .collect();
        // Inline modules, with their brace depth, to know the scope of each token.
        let mut scope_at = Vec::with_capacity(toks.len());
        {
            let mut scope = me.module.clone();
            let mut stack: Vec<i32> = Vec::new();
            let mut depth = 0i32;
            let mut pending: Option<String> = None;
            for (k, (t, _)) in toks.iter().enumerate() {
                match t {
                    Tok::Ident(s) if s == "mod" => {
                        if let (Some((Tok::Ident(n), _)), Some((Tok::Punct('{'), _))) =
                            (toks.get(k + 1), toks.get(k + 2))
                        {
                            pending = Some(n.clone());
                        }
                    }
                    Tok::Punct('{') => {
                        depth += 1;
                        if let Some(n) = pending.take() {
                            scope.push(n);
                            children.insert(scope.clone());
                            stack.push(depth);
                        }
                    }
                    Tok::Punct('}') => {
                        if stack.last() == Some(&depth) {
                            stack.pop();
                            scope.pop();
                        }
                        depth -= 1;
                    }
                    _ => {}
                }
                scope_at.push(scope.clone());
            }
        }
        let mut edges: Vec<(Target, Evidence)> = Vec::new();
        // Imports (per file; inline modules' imports are kept apart by their scope prefix).
        let mut aliases: BTreeMap<Vec<String>, BTreeMap<String, Target>> = BTreeMap::new();
        let mut k = 0;
        let mut in_use = vec![false; toks.len()];
        while k < toks.len() {
            if toks[k].0 == Tok::Ident("use".into()) {
                let line = toks[k].1;
                let scope = scope_at[k].clone();
                let start = k;
                let mut j = k + 1;
                let mut leaves = Vec::new();
                parse_use_tree(&toks, &mut j, &[], &mut leaves);
                while j < toks.len() && toks[j].0 != Tok::Punct(';') {
                    j += 1;
                }
                for f in &mut in_use[start..(j + 1).min(toks.len())] {
                    *f = true;
                }
                let scope_aliases = aliases.entry(scope.clone()).or_default();
                for leaf in leaves {
                    let t = if leaf.segs.first().map(String::as_str) == Some("::") {
                        Target::External
                    } else {
                        absolute(me.krate, &scope, &leaf.segs, scope_aliases, &children)
                    };
                    edges.push((
                        t.clone(),
                        Evidence {
                            line,
                            path: leaf.segs.join("::"),
                        },
                    ));
                    if let Some(name) = leaf.binds {
                        scope_aliases.insert(name, t);
                    }
                }
                k = j + 1;
            } else {
                k += 1;
            }
        }
        // Inline paths: `head :: seg :: ...` not preceded by `::` or `$`.
        let empty = BTreeMap::new();
        let mut k = 0;
        while k < toks.len() {
            let starts = !in_use[k]
                && matches!(toks[k].0, Tok::Ident(_))
                && matches!(toks.get(k + 1), Some((Tok::Path, _)))
                && !matches!(
                    k.checked_sub(1).map(|p| &toks[p].0),
                    Some(Tok::Path) | Some(Tok::Punct('$'))
                );
            if !starts {
                k += 1;
                continue;
            }
            let line = toks[k].1;
            let scope = &scope_at[k];
            let mut segs = Vec::new();
            let mut j = k;
            while let Some((Tok::Ident(s), _)) = toks.get(j) {
                segs.push(s.clone());
                if matches!(toks.get(j + 1), Some((Tok::Path, _))) {
                    j += 2;
                } else {
                    j += 1;
                    break;
                }
            }
            let al = aliases.get(scope).unwrap_or(&empty);
            let t = absolute(me.krate, scope, &segs, al, &children);
            edges.push((
                t,
                Evidence {
                    line,
                    path: segs.join("::"),
                },
            ));
            k = j.max(k + 1);
        }
        let out = graph.get_mut(path).expect("inserted above");
        for (t, ev) in edges {
            let Target::Local(krate, abs) = t else {
                continue;
            };
            if let Some(to) = resolve(&index, krate, &abs) {
                if &to != path {
                    out.entry(to).or_insert(ev);
                }
            }
        }
    }
    graph
}

/// Strongly connected components with more than one file (Tarjan, iterative over small graphs
/// is not needed: the recursion depth is the number of files).
fn cyclic_components(graph: &Graph) -> Vec<Vec<String>> {
    struct St<'a> {
        g: &'a Graph,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        on: BTreeSet<&'a str>,
        stack: Vec<&'a str>,
        next: usize,
        out: Vec<Vec<String>>,
    }
    fn visit<'a>(s: &mut St<'a>, v: &'a str) {
        s.index.insert(v, s.next);
        s.low.insert(v, s.next);
        s.next += 1;
        s.stack.push(v);
        s.on.insert(v);
        let g = s.g;
        for w in g.get(v).into_iter().flat_map(|m| m.keys()) {
            let w = w.as_str();
            if !s.index.contains_key(w) {
                visit(s, w);
                let lw = s.low[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(lw);
            } else if s.on.contains(w) {
                let iw = s.index[w];
                let lv = s.low.get_mut(v).unwrap();
                *lv = (*lv).min(iw);
            }
        }
        if s.low[v] == s.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = s.stack.pop().unwrap();
                s.on.remove(w);
                comp.push(w.to_string());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                s.out.push(comp);
            }
        }
    }
    let mut s = St {
        g: graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        on: BTreeSet::new(),
        stack: Vec::new(),
        next: 0,
        out: Vec::new(),
    };
    for v in graph.keys() {
        if !s.index.contains_key(v.as_str()) {
            visit(&mut s, v);
        }
    }
    s.out.sort();
    s.out
}

/// The cycles to report: for each edge inside a cyclic component, the shortest cycle through
/// it, each cycle once (rotated to start at its least file). Every offending edge is in one.
fn cycles(graph: &Graph) -> Vec<Vec<String>> {
    let mut found = BTreeSet::new();
    for comp in cyclic_components(graph) {
        let inside: BTreeSet<&str> = comp.iter().map(String::as_str).collect();
        for a in &comp {
            for b in graph[a].keys().filter(|b| inside.contains(b.as_str())) {
                // Shortest path b -> a within the component.
                let mut prev: BTreeMap<&str, &str> = BTreeMap::new();
                let mut queue = VecDeque::from([b.as_str()]);
                let mut seen = BTreeSet::from([b.as_str()]);
                while let Some(v) = queue.pop_front() {
                    if v == a {
                        break;
                    }
                    for w in graph[v].keys().map(String::as_str) {
                        if inside.contains(w) && seen.insert(w) {
                            prev.insert(w, v);
                            queue.push_back(w);
                        }
                    }
                }
                let mut path = vec![a.as_str()];
                let mut v = a.as_str();
                while v != b.as_str() {
                    v = prev[v];
                    path.push(v);
                }
                path.reverse(); // b ... a
                // Cycle as a -> b -> ... -> a.
                let mut cyc: Vec<String> = vec![a.clone()];
                cyc.extend(path[..path.len() - 1].iter().map(|s| s.to_string()));
                // Rotate to start at the least file.
                let body = &cyc[..];
                let m = (0..body.len()).min_by_key(|&i| &body[i]).unwrap();
                let mut rot: Vec<String> =
                    body[m..].iter().chain(body[..m].iter()).cloned().collect();
                rot.push(rot[0].clone());
                found.insert(rot);
            }
        }
    }
    found.into_iter().collect()
}

/// One cycle as `a.rs -> b.rs -> a.rs`, each arrow with the line and path that makes it.
fn describe(graph: &Graph, cyc: &[String]) -> String {
    let mut s = cyc.join(" -> ");
    for w in cyc.windows(2) {
        let ev = &graph[&w[0]][&w[1]];
        s.push_str(&format!(
            "\n    {}:{} names `{}` ({})",
            w[0], ev.line, ev.path, w[1]
        ));
    }
    s
}

// ---------------------------------------------------------------------------------------------
// The tree.

fn source_files() -> Vec<(String, String)> {
    fn walk(dir: &Path, root: &Path, out: &mut Vec<(String, String)>) {
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(&p, root, out);
            } else if p.extension().is_some_and(|e| e == "rs") {
                let rel = p
                    .strip_prefix(root)
                    .unwrap()
                    .to_string_lossy()
                    .replace('\\', "/");
                let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{rel}: {e}"));
                out.push((rel, text));
            }
        }
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out = Vec::new();
    walk(&root.join("src"), root, &mut out);
    assert!(out.len() > 50, "found only {} files under src/", out.len());
    out
}

fn oversized(files: &[(String, String)]) -> Vec<String> {
    let mut out = Vec::new();
    for (path, text) in files {
        let n = text.lines().count();
        let is_cli = path.starts_with("src/cli/") && path.matches('/').count() == 2;
        if is_cli && n > MAX_CLI_LINES {
            out.push(format!(
                "{path}: {n} lines (src/cli/*.rs: at most {MAX_CLI_LINES})"
            ));
        } else if n > MAX_LINES && !LONG_FILE_EXEMPT.contains(&path.as_str()) {
            out.push(format!("{path}: {n} lines (at most {MAX_LINES})"));
        }
    }
    out
}

#[test]
fn no_module_imports_one_that_imports_it_back() {
    let files = source_files();
    let graph = module_graph(&files);
    let edges: usize = graph.values().map(BTreeMap::len).sum();
    assert!(
        edges > 100,
        "only {edges} edges: the checker has gone blind"
    );
    let found = cycles(&graph);
    let report: Vec<String> = found.iter().map(|c| describe(&graph, c)).collect();
    assert!(
        found.is_empty(),
        "{} import cycle(s) between module files (docs/architecture.md, \"Dependencies between modules\"):\n{}",
        found.len(),
        report.join("\n")
    );
}

#[test]
fn no_file_is_oversized() {
    let files = source_files();
    let big = oversized(&files);
    assert!(big.is_empty(), "oversized files:\n{}", big.join("\n"));
}

// ---------------------------------------------------------------------------------------------
// The checker on files with known answers.

fn synthetic(files: &[(&str, &str)]) -> Vec<(String, String)> {
    files
        .iter()
        .map(|(p, t)| (p.to_string(), t.to_string()))
        .collect()
}

fn cycle_strings(files: &[(String, String)]) -> Vec<String> {
    cycles(&module_graph(files))
        .iter()
        .map(|c| c.join(" -> "))
        .collect()
}

#[test]
fn checker_finds_a_cycle_and_a_parent_child_cycle() {
    let files = synthetic(&[
        ("src/lib.rs", "pub mod a;\npub mod b;\npub mod p;\n"),
        // a -> b by a multi-line grouped use, b -> a by an inline path.
        (
            "src/a.rs",
            "use crate::{\n    b::{self, Thing},\n    p,\n};\npub fn g() {}\n",
        ),
        (
            "src/b.rs",
            "pub struct Thing;\npub fn f() { crate::a::g(); }\n",
        ),
        // p re-exports its child, the child names a type defined in p.
        (
            "src/p/mod.rs",
            "mod c;\npub use c::X;\npub struct Shared;\n",
        ),
        ("src/p/c.rs", "use super::Shared;\npub struct X(Shared);\n"),
    ]);
    let found = cycle_strings(&files);
    assert_eq!(
        found,
        vec![
            "src/a.rs -> src/b.rs -> src/a.rs",
            "src/p/c.rs -> src/p/mod.rs -> src/p/c.rs"
        ],
    );
}

#[test]
fn checker_resolves_relative_paths_aliases_and_the_binary() {
    let files = synthetic(&[
        ("src/lib.rs", "pub mod x;\n"),
        ("src/x/mod.rs", "pub mod y;\npub mod z;\npub fn top() {}\n"),
        // `self::` in a mod.rs is the module itself; `super::super` from an inline module.
        (
            "src/x/y.rs",
            "mod inner { fn f() { super::super::z::go(); } }\n",
        ),
        // z reaches y through an alias of its parent module.
        (
            "src/x/z.rs",
            "use crate::x as here;\npub fn go() { here::y::nothing(); }\n",
        ),
        ("src/main.rs", "mod cli;\n"),
        (
            "src/cli/mod.rs",
            "use hfta::x::top;\npub fn run() { crate::cli::helper::h(); }\nmod helper;\n",
        ),
        ("src/cli/helper.rs", "pub fn h() { super::run(); }\n"),
    ]);
    let g = module_graph(&files);
    let has = |a: &str, b: &str| g[a].contains_key(b);
    assert!(has("src/x/y.rs", "src/x/z.rs"));
    assert!(has("src/x/z.rs", "src/x/y.rs"));
    assert!(has("src/cli/mod.rs", "src/x/mod.rs"));
    assert!(has("src/cli/mod.rs", "src/cli/helper.rs"));
    assert!(
        !has("src/x/mod.rs", "src/x/y.rs"),
        "`pub mod y;` is no edge"
    );
    assert_eq!(
        cycle_strings(&files),
        vec![
            "src/cli/helper.rs -> src/cli/mod.rs -> src/cli/helper.rs",
            "src/x/y.rs -> src/x/z.rs -> src/x/y.rs",
        ],
    );
}

#[test]
fn checker_finds_nothing_in_a_clean_tree() {
    let files = synthetic(&[
        (
            "src/lib.rs",
            "//! Uses crate::b::Thing in a doc comment only.\npub mod a;\npub mod b;\npub mod p;\n",
        ),
        (
            "src/a.rs",
            "use crate::b::Thing;\nuse std::io;\npub fn g(_: Thing) -> io::Result<()> { Ok(()) }\n",
        ),
        (
            "src/b.rs",
            concat!(
                "pub struct Thing;\n",
                "// crate::a::g() in a comment\n",
                "/* crate::a::g() /* nested */ still a comment */\n",
                "pub const S: &str = \"crate::a::g\";\n",
                "pub const R: &str = r#\"crate::a::g \"quoted\"\"#;\n",
                "pub const C: char = '\"';\n",
                "pub fn f<'a>(x: &'a str) -> &'a str { x }\n",
                "#[cfg(test)]\nmod tests {\n    use crate::a::g;\n    #[test]\n    fn t() { g(crate::b::Thing); }\n}\n",
            ),
        ),
        // The parent re-exports the child; the child needs nothing of the parent.
        (
            "src/p/mod.rs",
            "mod c;\npub use c::X;\npub fn make() -> X { c::X }\n",
        ),
        (
            "src/p/c.rs",
            "use crate::b::Thing;\npub struct X;\n#[cfg(test)]\nmod tests { use super::super::make; }\n",
        ),
    ]);
    let g = module_graph(&files);
    assert!(g["src/a.rs"].contains_key("src/b.rs"));
    assert!(g["src/p/mod.rs"].contains_key("src/p/c.rs"));
    assert!(g["src/p/c.rs"].contains_key("src/b.rs"));
    assert!(
        !g["src/b.rs"].contains_key("src/a.rs"),
        "{:?}",
        g["src/b.rs"]
    );
    assert_eq!(cycle_strings(&files), Vec::<String>::new());
}

#[test]
fn size_rule_counts_cli_and_exemptions() {
    let long = "x\n".repeat(650);
    let mid = "x\n".repeat(350);
    let files = synthetic(&[
        ("src/rollout/cpu/lanes.rs", &long),
        ("src/big.rs", &long),
        ("src/cli/plan.rs", &mid),
        ("src/yard/drive.rs", &mid),
    ]);
    let big = oversized(&files);
    assert_eq!(big.len(), 2, "{big:?}");
    assert!(big[0].starts_with("src/big.rs: 650"));
    assert!(big[1].starts_with("src/cli/plan.rs: 350"));
}

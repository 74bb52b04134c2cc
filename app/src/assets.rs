//! The browser bundle's file names. `scripts/build.sh` names the script, the wasm and the
//! stylesheet after their content (`shopkeeper.<16 hex>.js`) and writes `hash.txt` in the site
//! folder, in the format Leptos's `HydrationScripts` reads (`js: …`, `wasm: …`, `css: …`).
//! A name that changes with the content can be cached for a year: a new build is a new name.

use std::path::Path;

/// How long a browser may keep a content-named asset without asking again.
pub const IMMUTABLE: &str = "public, max-age=31536000, immutable";
/// Every other static file: kept, but revalidated before each use.
pub const REVALIDATE: &str = "no-cache";

/// The hashes of `hash.txt` (`js`, `wasm`, `css`), when the file exists and names all three.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Hashes {
    pub js: String,
    pub wasm: String,
    pub css: String,
}

impl Hashes {
    /// Reads `hash.txt`: `None` when it is missing; an error names the file and what is wrong.
    pub fn read(path: &Path) -> Result<Option<Hashes>, String> {
        let text = match std::fs::read_to_string(path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(format!("{}: {e}", path.display())),
        };
        Self::parse(&text).map(Some).map_err(|e| format!("{}: {e}", path.display()))
    }

    pub fn parse(text: &str) -> Result<Hashes, String> {
        let mut found = [None, None, None];
        for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let (kind, hash) = line
                .split_once(':')
                .ok_or_else(|| format!("line {}: expected `kind: hash`", n + 1))?;
            let hash = hash.trim();
            if !is_hash(hash) {
                return Err(format!("line {}: `{hash}` is not 16 hex digits", n + 1));
            }
            let slot = match kind.trim() {
                "js" => 0,
                "wasm" => 1,
                "css" => 2,
                other => return Err(format!("line {}: unknown asset kind `{other}`", n + 1)),
            };
            found[slot] = Some(hash.to_owned());
        }
        match found {
            [Some(js), Some(wasm), Some(css)] => Ok(Hashes { js, wasm, css }),
            _ => Err("expected a js, a wasm and a css hash".to_owned()),
        }
    }
}

fn is_hash(s: &str) -> bool {
    s.len() == 16 && s.bytes().all(|b| b.is_ascii_hexdigit() && !b.is_ascii_uppercase())
}

/// Whether a request path names a content-named asset (`/pkg/NAME.<16 hex>.EXT`, also with a
/// `.gz` or `.br` suffix), which may be cached for good.
pub fn is_content_named(path: &str) -> bool {
    let Some(file) = path.strip_prefix("/pkg/") else { return false };
    if file.contains('/') {
        return false;
    }
    let mut parts = file.split('.');
    let (Some(_name), Some(hash), Some(_ext)) = (parts.next(), parts.next(), parts.next()) else {
        return false;
    };
    is_hash(hash)
}

/// The stylesheet's address for this site: content-named when the build wrote `hash.txt`.
/// Leptos reads the same file (its path in `LeptosOptions::hash_file`) for the script and the
/// wasm on every render; so does this, a few bytes from the page cache.
pub fn stylesheet_href(options: &leptos::config::LeptosOptions) -> String {
    let name = options.output_name.as_ref();
    let pkg = options.site_pkg_dir.as_ref();
    let hashes = options
        .hash_files
        .then(|| Hashes::read(Path::new(options.hash_file.as_ref())).ok().flatten())
        .flatten();
    match hashes {
        Some(h) => format!("/{pkg}/{name}.{}.css", h.css),
        None => format!("/{pkg}/{name}.css"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn content_names_are_recognised_and_nothing_else() {
        for (path, expected) in [
            ("/pkg/shopkeeper.0123456789abcdef.wasm", true),
            ("/pkg/shopkeeper.0123456789abcdef.wasm.gz", true),
            ("/pkg/shopkeeper.0123456789abcdef.css", true),
            ("/pkg/shopkeeper.wasm", false),
            ("/pkg/shopkeeper.css", false),
            ("/pkg/shopkeeper.0123456789ABCDEF.js", false),
            ("/pkg/shopkeeper.0123456789abcde.js", false),
            ("/pkg/a/shopkeeper.0123456789abcdef.js", false),
            ("/studies/shopkeeper.0123456789abcdef.js", false),
        ] {
            assert_eq!(is_content_named(path), expected, "{path}");
        }
    }

    #[test]
    fn hash_files_parse_or_say_what_is_wrong() {
        let good = "js: 0123456789abcdef\nwasm: 1123456789abcdef\ncss: 2123456789abcdef\n";
        assert_eq!(Hashes::parse(good).unwrap().css, "2123456789abcdef");
        assert_eq!(
            Hashes::parse("js: 0123456789abcdef\n").unwrap_err(),
            "expected a js, a wasm and a css hash"
        );
        assert!(Hashes::parse("js 0123").unwrap_err().starts_with("line 1:"));
        assert!(Hashes::parse("jpg: 0123456789abcdef").unwrap_err().contains("unknown asset kind"));
        assert!(Hashes::parse("js: ../../etc").unwrap_err().contains("not 16 hex digits"));
    }
}

//! Who a client is: the token it gives in Hello names an identity. A server started with
//! `--token` (or `RELIT_TOKEN`) has one identity, `default`; with `--token-file`, one per line:
//!
//! ```text
//! # NAME TOKEN [admin]
//! alice  3c9f0b7d2e8a41f6
//! farm   9a1d44c0b2e35f87 admin
//! ```
//!
//! A server with no token (loopback or a Unix socket only) trusts every local client as the one
//! identity `local`. Jobs belong to the identity that submitted them; only it, or an `admin`,
//! may cancel them. Tokens are compared in constant time, and every entry is compared, so the
//! time a refusal takes says nothing about which token came close.
use std::path::Path;

use subtle::ConstantTimeEq;

/// Who is on a connection.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Identity {
    pub name: String,
    pub admin: bool,
}

impl Identity {
    /// The identity of every client of a server without tokens.
    pub fn local() -> Identity {
        Identity { name: "local".into(), admin: false }
    }

    /// Whether this identity may act on what `owner` made (cancel its job).
    pub fn may_manage(&self, owner: &str) -> bool {
        self.admin || self.name == owner
    }
}

#[derive(Debug, Clone)]
struct Entry {
    name: String,
    token: Vec<u8>,
    admin: bool,
}

/// The tokens a server accepts (none: no authentication).
#[derive(Debug, Clone, Default)]
pub struct Tokens(Vec<Entry>);

/// The longest token file read (a department's list of tokens is a few kB).
const MAX_TOKEN_FILE: u64 = 1 << 20;

impl Tokens {
    pub fn none() -> Tokens {
        Tokens(Vec::new())
    }

    /// One token, identity `default`; `where_` names its origin in a refusal.
    pub fn single(token: &str, where_: &str) -> Result<Tokens, String> {
        let t = token.trim();
        if t.is_empty() {
            return Err(format!("{where_}: the token is empty (an empty token would let anyone in)"));
        }
        Ok(Tokens(vec![Entry { name: "default".into(), token: t.as_bytes().to_vec(), admin: true }]))
    }

    /// Reads a token file (format in the module docs).
    pub fn from_file(path: &Path) -> Result<Tokens, String> {
        let what = |m: String| format!("--token-file {}: {m}", path.display());
        let meta = std::fs::metadata(path).map_err(|e| what(e.to_string()))?;
        if !meta.is_file() {
            return Err(what("not a regular file".into()));
        }
        if meta.len() > MAX_TOKEN_FILE {
            return Err(what(format!("{} bytes: longer than the {MAX_TOKEN_FILE} a token file may be", meta.len())));
        }
        let text = std::fs::read_to_string(path).map_err(|e| what(e.to_string()))?;
        Tokens::parse(&text).map_err(what)
    }

    fn parse(text: &str) -> Result<Tokens, String> {
        let mut entries: Vec<Entry> = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            // Never echo a line back: it holds a token.
            let words: Vec<&str> = line.split_whitespace().collect();
            let (name, token, admin) = match words.as_slice() {
                [token] => ("default", *token, true),
                [name, token] => (*name, *token, false),
                [name, token, "admin"] => (*name, *token, true),
                _ => return Err(format!("line {}: expected NAME TOKEN [admin]", i + 1)),
            };
            if entries.iter().any(|e| e.name == name) {
                return Err(format!("line {}: identity {name:?} is given twice", i + 1));
            }
            if entries.iter().any(|e| e.token == token.as_bytes()) {
                return Err(format!("line {}: the same token as an earlier line (each identity needs its own)", i + 1));
            }
            entries.push(Entry { name: name.to_string(), token: token.as_bytes().to_vec(), admin });
        }
        if entries.is_empty() {
            return Err("no tokens in the file".into());
        }
        Ok(Tokens(entries))
    }

    /// Whether clients must give a token.
    pub fn required(&self) -> bool {
        !self.0.is_empty()
    }

    /// The identity `given` names, if any (a server without tokens: `local`).
    pub fn check(&self, given: &str) -> Option<Identity> {
        if self.0.is_empty() {
            return Some(Identity::local());
        }
        let mut found = None;
        for e in &self.0 {
            // `ct_eq` on slices of different lengths is false at once: lengths are not secret.
            if bool::from(e.token.as_slice().ct_eq(given.as_bytes())) && found.is_none() {
                found = Some(Identity { name: e.name.clone(), admin: e.admin });
            }
        }
        found
    }

    /// Identity names, for the log.
    pub fn names(&self) -> Vec<&str> {
        self.0.iter().map(|e| e.name.as_str()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_tokens_are_refused() {
        for t in ["", "   ", "\n"] {
            let e = Tokens::single(t, "--token").unwrap_err();
            assert!(e.contains("empty"), "{e}");
        }
        assert!(Tokens::parse("# only a comment\n").unwrap_err().contains("no tokens"));
    }

    #[test]
    fn token_files_name_identities() {
        let t = Tokens::parse("alice  s3cret-a\n# comment\nfarm s3cret-f admin  # the farm\n").unwrap();
        assert_eq!(t.check("s3cret-a"), Some(Identity { name: "alice".into(), admin: false }));
        assert_eq!(t.check("s3cret-f"), Some(Identity { name: "farm".into(), admin: true }));
        assert_eq!(t.check("s3cret"), None);
        assert_eq!(t.check(""), None);
        let alice = t.check("s3cret-a").unwrap();
        assert!(alice.may_manage("alice") && !alice.may_manage("bob"));
        assert!(t.check("s3cret-f").unwrap().may_manage("bob"));
        let e = Tokens::parse("alice tok1\nalice tok2\n").unwrap_err();
        assert!(e.contains("line 2") && e.contains("twice"), "{e}");
        let e = Tokens::parse("alice tok1\nbob tok1\n").unwrap_err();
        assert!(e.contains("line 2") && !e.contains("tok1"), "{e}");
        let e = Tokens::parse("a b c d\n").unwrap_err();
        assert!(e.contains("line 1") && !e.contains("a b c d"), "refusals never echo the line: {e}");
    }

    #[test]
    fn without_tokens_everyone_is_local() {
        let t = Tokens::none();
        assert!(!t.required());
        assert_eq!(t.check("anything"), Some(Identity::local()));
    }
}

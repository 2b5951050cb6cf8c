//! A small JSON reader for rig files (RFC 8259), written for the messages a TD needs rather than
//! for speed: every value keeps its line and column, object members keep file order and
//! duplicates (so the validator can report them), and numbers keep their text as written.
//!
//! One extension: `NaN`, `Infinity` and `inf` (any case, optionally signed) are read as
//! non-finite numbers instead of syntax errors, so the validator can say "light "key": field
//! "intensity": NaN is not a finite number" instead of pointing at a column. Overflowing literals
//! such as `1e999` are ordinary numbers here; the validator finds them infinite when it converts.
//!
//! Untrusted input: nesting is capped at [`MAX_DEPTH`], so a hostile file cannot overflow the
//! stack; everything else is linear in the input.

/// Deepest nesting of arrays and objects accepted (a rig needs 4).
pub const MAX_DEPTH: usize = 64;

/// A 1-based line and column (columns count characters, not bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pos {
    pub line: u32,
    pub column: u32,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Number {
    /// The literal as written (`-1`, `1e999`, `NaN`): messages quote it.
    pub text: String,
    /// Its value as f64; NaN or infinite for the non-finite words and for overflow.
    pub value: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Null,
    Bool(bool),
    Number(Number),
    String(String),
    Array(Vec<Node>),
    Object(Vec<Member>),
}

impl Value {
    /// "a string", "an array", ... for "expected X, found Y" messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Value::Null => "null",
            Value::Bool(_) => "a boolean",
            Value::Number(_) => "a number",
            Value::String(_) => "a string",
            Value::Array(_) => "an array",
            Value::Object(_) => "an object",
        }
    }
}

/// A value and where it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    pub value: Value,
    pub pos: Pos,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    pub key: String,
    pub key_pos: Pos,
    pub value: Node,
}

#[derive(Debug, Clone, PartialEq)]
pub struct SyntaxError {
    pub pos: Pos,
    pub message: String,
}

/// Parses one JSON document (a leading UTF-8 byte-order mark is skipped).
pub fn parse(text: &str) -> Result<Node, SyntaxError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut p = Parser { s: text.as_bytes(), i: 0, line: 1, column: 1, depth: 0 };
    p.skip_ws();
    let node = p.value()?;
    p.skip_ws();
    if p.i < p.s.len() {
        return Err(p.error(format!("unexpected {} after the end of the document", p.describe_here())));
    }
    Ok(node)
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
    line: u32,
    column: u32,
    depth: usize,
}

impl Parser<'_> {
    fn pos(&self) -> Pos {
        Pos { line: self.line, column: self.column }
    }

    fn error(&self, message: String) -> SyntaxError {
        SyntaxError { pos: self.pos(), message }
    }

    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }

    /// Advances one byte, keeping line and column (a column per character: UTF-8 continuation
    /// bytes do not count).
    fn bump(&mut self) {
        let b = self.s[self.i];
        self.i += 1;
        if b == b'\n' {
            self.line += 1;
            self.column = 1;
        } else if b & 0xC0 != 0x80 {
            self.column += 1;
        }
    }

    /// What is at the cursor, for messages: `'x'`, `end of file`.
    fn describe_here(&self) -> String {
        match self.peek() {
            None => "end of file".to_string(),
            Some(_) => {
                let rest = std::str::from_utf8(&self.s[self.i..]).unwrap_or("");
                match rest.chars().next() {
                    Some(c) if c.is_control() => format!("character U+{:04X}", c as u32),
                    Some(c) => format!("'{c}'"),
                    None => "end of file".to_string(),
                }
            }
        }
    }

    fn skip_ws(&mut self) {
        while let Some(b' ' | b'\t' | b'\n' | b'\r') = self.peek() {
            self.bump();
        }
    }

    fn value(&mut self) -> Result<Node, SyntaxError> {
        let pos = self.pos();
        let value = match self.peek() {
            None => return Err(self.error("expected a value, found end of file".to_string())),
            Some(b'{') => self.object()?,
            Some(b'[') => self.array()?,
            Some(b'"') => Value::String(self.string()?),
            Some(b'-' | b'+' | b'0'..=b'9') => self.number()?,
            Some(b) if b.is_ascii_alphabetic() => self.word(String::new(), pos)?,
            Some(_) => return Err(self.error(format!("expected a value, found {}", self.describe_here()))),
        };
        Ok(Node { value, pos })
    }

    fn enter(&mut self) -> Result<(), SyntaxError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return Err(self.error(format!("nested deeper than {MAX_DEPTH} levels")));
        }
        Ok(())
    }

    fn object(&mut self) -> Result<Value, SyntaxError> {
        self.enter()?;
        self.bump(); // '{'
        let mut members = Vec::new();
        self.skip_ws();
        if self.peek() == Some(b'}') {
            self.bump();
            self.depth -= 1;
            return Ok(Value::Object(members));
        }
        loop {
            self.skip_ws();
            if self.peek() != Some(b'"') {
                return Err(self.error(format!("expected a member name in double quotes, found {}", self.describe_here())));
            }
            let key_pos = self.pos();
            let key = self.string()?;
            self.skip_ws();
            if self.peek() != Some(b':') {
                return Err(self.error(format!("expected ':' after \"{key}\", found {}", self.describe_here())));
            }
            self.bump();
            self.skip_ws();
            let value = self.value()?;
            members.push(Member { key, key_pos, value });
            self.skip_ws();
            match self.peek() {
                Some(b',') => {
                    self.bump();
                    self.skip_ws();
                    if self.peek() == Some(b'}') {
                        return Err(self.error("trailing ',' before '}'".to_string()));
                    }
                }
                Some(b'}') => {
                    self.bump();
                    self.depth -= 1;
                    return Ok(Value::Object(members));
                }
                _ => return Err(self.error(format!("expected ',' or '}}' after an object member, found {}", self.describe_here()))),
            }
        }
    }

    fn array(&mut self) -> Result<Value, SyntaxError> {
        self.enter()?;
        self.bump(); // '['
        let mut items = Vec::new();
        self.skip_ws();
        if self.peek() == Some(b']') {
            self.bump();
            self.depth -= 1;
            return Ok(Value::Array(items));
        }
        loop {
            self.skip_ws();
            items.push(self.value()?);
            self.skip_ws();
            match self.peek() {
                Some(b',') => {
                    self.bump();
                    self.skip_ws();
                    if self.peek() == Some(b']') {
                        return Err(self.error("trailing ',' before ']'".to_string()));
                    }
                }
                Some(b']') => {
                    self.bump();
                    self.depth -= 1;
                    return Ok(Value::Array(items));
                }
                _ => return Err(self.error(format!("expected ',' or ']' after an array element, found {}", self.describe_here()))),
            }
        }
    }

    fn string(&mut self) -> Result<String, SyntaxError> {
        self.bump(); // opening quote
        let mut out: Vec<u8> = Vec::new();
        loop {
            match self.peek() {
                None => return Err(self.error("unterminated string (missing closing '\"')".to_string())),
                Some(b'"') => {
                    self.bump();
                    // The input is a &str and escapes push whole characters, so this is UTF-8.
                    return Ok(String::from_utf8(out).expect("string content is UTF-8"));
                }
                Some(b'\\') => {
                    self.bump();
                    let c = match self.peek() {
                        Some(b'"') => '"',
                        Some(b'\\') => '\\',
                        Some(b'/') => '/',
                        Some(b'b') => '\u{8}',
                        Some(b'f') => '\u{c}',
                        Some(b'n') => '\n',
                        Some(b'r') => '\r',
                        Some(b't') => '\t',
                        Some(b'u') => {
                            self.bump();
                            let c = self.unicode_escape()?;
                            let mut buf = [0u8; 4];
                            out.extend_from_slice(c.encode_utf8(&mut buf).as_bytes());
                            continue;
                        }
                        _ => return Err(self.error(format!("invalid escape '\\' followed by {}", self.describe_here()))),
                    };
                    self.bump();
                    out.push(c as u8);
                }
                Some(b) if b < 0x20 => {
                    return Err(self.error(format!("{} inside a string (write it as an escape, e.g. \\n)", self.describe_here())))
                }
                Some(b) => {
                    out.push(b);
                    self.bump();
                }
            }
        }
    }

    /// After `\u`: four hex digits, and a second `\uXXXX` for a surrogate pair.
    fn unicode_escape(&mut self) -> Result<char, SyntaxError> {
        let hi = self.hex4()?;
        if (0xD800..0xDC00).contains(&hi) {
            if self.peek() == Some(b'\\') && self.s.get(self.i + 1) == Some(&b'u') {
                self.bump();
                self.bump();
                let lo = self.hex4()?;
                if (0xDC00..0xE000).contains(&lo) {
                    let c = 0x10000 + ((hi - 0xD800) << 10) + (lo - 0xDC00);
                    return Ok(char::from_u32(c).expect("valid surrogate pair"));
                }
            }
            return Err(self.error("unpaired UTF-16 surrogate in a \\u escape".to_string()));
        }
        char::from_u32(hi).ok_or_else(|| self.error("unpaired UTF-16 surrogate in a \\u escape".to_string()))
    }

    fn hex4(&mut self) -> Result<u32, SyntaxError> {
        let mut v = 0u32;
        for _ in 0..4 {
            let d = match self.peek() {
                Some(b) if b.is_ascii_hexdigit() => (b as char).to_digit(16).unwrap(),
                _ => return Err(self.error(format!("expected 4 hex digits after \\u, found {}", self.describe_here()))),
            };
            v = v * 16 + d;
            self.bump();
        }
        Ok(v)
    }

    fn digits(&mut self, text: &mut String) -> usize {
        let mut n = 0;
        while let Some(b @ b'0'..=b'9') = self.peek() {
            text.push(b as char);
            self.bump();
            n += 1;
        }
        n
    }

    fn number(&mut self) -> Result<Value, SyntaxError> {
        let start = self.pos();
        let mut text = String::new();
        if let Some(sign @ (b'-' | b'+')) = self.peek() {
            text.push(sign as char);
            self.bump();
            if matches!(self.peek(), Some(b) if b.is_ascii_alphabetic()) {
                return self.word(text, start);
            }
            if sign == b'+' {
                return Err(SyntaxError { pos: start, message: "a number cannot start with '+'".to_string() });
            }
        }
        let int_start = self.pos();
        let n = self.digits(&mut text);
        if n == 0 {
            return Err(self.error(format!("expected a digit, found {}", self.describe_here())));
        }
        if n > 1 && text.trim_start_matches('-').starts_with('0') {
            return Err(SyntaxError { pos: int_start, message: "a number cannot have a leading zero".to_string() });
        }
        if self.peek() == Some(b'.') {
            text.push('.');
            self.bump();
            if self.digits(&mut text) == 0 {
                return Err(self.error(format!("expected a digit after '.', found {}", self.describe_here())));
            }
        }
        if let Some(e @ (b'e' | b'E')) = self.peek() {
            text.push(e as char);
            self.bump();
            if let Some(s @ (b'+' | b'-')) = self.peek() {
                text.push(s as char);
                self.bump();
            }
            if self.digits(&mut text) == 0 {
                return Err(self.error(format!("expected a digit in the exponent, found {}", self.describe_here())));
            }
        }
        if matches!(self.peek(), Some(b) if b.is_ascii_alphanumeric() || b == b'.' || b == b'_') {
            return Err(self.error(format!("unexpected {} in a number", self.describe_here())));
        }
        // Rust's float parser accepts exactly this grammar and rounds correctly; overflow gives inf.
        let value = text.parse::<f64>().expect("JSON number grammar parses as f64");
        Ok(Value::Number(Number { text, value }))
    }

    /// A bare word: `true`, `false`, `null`, or a non-finite number word (see the module docs).
    /// `sign` is a sign already consumed.
    fn word(&mut self, sign: String, start: Pos) -> Result<Value, SyntaxError> {
        let mut word = String::new();
        while let Some(b) = self.peek() {
            if !(b.is_ascii_alphanumeric() || b == b'_') {
                break;
            }
            word.push(b as char);
            self.bump();
        }
        let negative = sign == "-";
        match (sign.is_empty(), word.as_str()) {
            (true, "true") => return Ok(Value::Bool(true)),
            (true, "false") => return Ok(Value::Bool(false)),
            (true, "null") => return Ok(Value::Null),
            _ => {}
        }
        let value = match word.to_ascii_lowercase().as_str() {
            "nan" => f64::NAN,
            "inf" | "infinity" if negative => f64::NEG_INFINITY,
            "inf" | "infinity" => f64::INFINITY,
            _ => {
                let hint = if sign.is_empty() { " (strings need double quotes)" } else { "" };
                return Err(SyntaxError { pos: start, message: format!("unexpected word '{sign}{word}'{hint}") });
            }
        };
        Ok(Value::Number(Number { text: format!("{sign}{word}"), value }))
    }
}

//! Input mutations: bytes, lines and tokens. Self-contained (no crate imports) so the fuzz
//! smoke test of the main workspace includes this same file with `#[path]`.

/// SplitMix64: small, fast and reproducible.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n` > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    pub fn chance(&mut self, one_in: usize) -> bool {
        self.below(one_in) == 0
    }

    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// Values that break naive numeric code: non-finite, extreme, signed zero, integer limits,
/// empty, non-ASCII, separators.
pub const EDGE_VALUES: &[&str] = &[
    "NaN",
    "nan",
    "inf",
    "-inf",
    "Infinity",
    "1e308",
    "-1e308",
    "1e309",
    "4.9e-324",
    "-0",
    "-0.0",
    "0",
    "1",
    "-1",
    "2",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775808",
    "4294967296",
    "99999999999999999999999",
    "1.0D+02",
    "1e",
    ".",
    "+",
    "0x10",
    "",
    " ",
    "\"",
    "\"\"",
    ",",
    ",,",
    "=",
    "\u{e9}",
    "\u{1d11e}",
    "\u{feff}",
    "\u{0}",
    "\t",
    "\r",
    "*",
    "$",
    "[",
    "]",
    "{",
    "}",
    "'",
    "#",
    "nan.0",
];

/// Mutates seed inputs. `dictionary` holds format tokens (keywords, section names, keys).
pub struct Mutator {
    pub seeds: Vec<Vec<u8>>,
    pub dictionary: Vec<Vec<u8>>,
    /// Upper bound on a mutated input's size (keeps memory and per-input time sane).
    pub max_len: usize,
}

impl Mutator {
    pub fn new(seeds: Vec<Vec<u8>>, dictionary: &[&str]) -> Mutator {
        assert!(!seeds.is_empty(), "a fuzz target needs at least one seed");
        let max_len = 4 * seeds.iter().map(Vec::len).max().unwrap_or(0) + 4096;
        Mutator { seeds, dictionary: dictionary.iter().map(|d| d.as_bytes().to_vec()).collect(), max_len }
    }

    /// A seed with 1 to 8 stacked mutations.
    pub fn generate(&self, rng: &mut Rng) -> Vec<u8> {
        // The smaller of two random seeds: small inputs run faster and mutate more densely.
        let (a, b) = (rng.pick(&self.seeds), rng.pick(&self.seeds));
        let mut data = if a.len() <= b.len() { a.clone() } else { b.clone() };
        let rounds = 1 + rng.below(8);
        for _ in 0..rounds {
            self.mutate_once(rng, &mut data);
            data.truncate(self.max_len);
        }
        data
    }

    fn mutate_once(&self, rng: &mut Rng, data: &mut Vec<u8>) {
        match rng.below(14) {
            0 => bit_flip(rng, data),
            1 => random_byte(rng, data),
            2 => {
                if !data.is_empty() {
                    let at = rng.below(data.len());
                    data.remove(at);
                }
            }
            3 => {
                let at = rng.below(data.len() + 1);
                data.truncate(at);
            }
            4 => self.splice(rng, data),
            5 => line_op(rng, data, LineOp::Duplicate),
            6 => line_op(rng, data, LineOp::Delete),
            7 => line_op(rng, data, LineOp::Swap),
            8 => self.copy_line_from_seed(rng, data),
            9 | 10 => {
                let edge = *rng.pick(EDGE_VALUES);
                replace_token(rng, data, edge.as_bytes());
            }
            11 => {
                if !self.dictionary.is_empty() {
                    let word = rng.pick(&self.dictionary).clone();
                    if rng.chance(2) {
                        replace_token(rng, data, &word);
                    } else {
                        insert_line(rng, data, &word);
                    }
                }
            }
            12 => repeat_lines(rng, data),
            _ => numeric_tweak(rng, data),
        }
    }

    /// Head of `data` + tail of another seed.
    fn splice(&self, rng: &mut Rng, data: &mut Vec<u8>) {
        let other = rng.pick(&self.seeds);
        let cut = rng.below(data.len() + 1);
        let from = rng.below(other.len() + 1);
        data.truncate(cut);
        data.extend_from_slice(&other[from..]);
    }

    fn copy_line_from_seed(&self, rng: &mut Rng, data: &mut Vec<u8>) {
        let other = rng.pick(&self.seeds);
        let lines = line_spans(other);
        if lines.is_empty() {
            return;
        }
        let (a, b) = *rng.pick(&lines);
        let line = other[a..b].to_vec();
        insert_line(rng, data, &line);
    }
}

fn bit_flip(rng: &mut Rng, data: &mut [u8]) {
    if !data.is_empty() {
        let at = rng.below(data.len());
        data[at] ^= 1 << rng.below(8);
    }
}

fn random_byte(rng: &mut Rng, data: &mut Vec<u8>) {
    // Mostly structural ASCII bytes: they change meaning more often than random ones.
    const INTERESTING: &[u8] = b",*$=\"\n \t0123456789-.eE[]{}#";
    let byte = if rng.chance(2) { *rng.pick(INTERESTING) } else { rng.next() as u8 };
    let at = rng.below(data.len() + 1);
    if rng.chance(2) && at < data.len() {
        data[at] = byte;
    } else {
        data.insert(at, byte);
    }
}

/// (start, end) of each line, end excluding the newline.
fn line_spans(data: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut start = 0;
    for (i, &b) in data.iter().enumerate() {
        if b == b'\n' {
            spans.push((start, i));
            start = i + 1;
        }
    }
    if start < data.len() {
        spans.push((start, data.len()));
    }
    spans
}

enum LineOp {
    Duplicate,
    Delete,
    Swap,
}

fn line_op(rng: &mut Rng, data: &mut Vec<u8>, op: LineOp) {
    let spans = line_spans(data);
    if spans.is_empty() {
        return;
    }
    let (a, b) = *rng.pick(&spans);
    let line: Vec<u8> = data[a..b].to_vec();
    match op {
        LineOp::Duplicate => {
            let mut copy = line;
            copy.push(b'\n');
            data.splice(a..a, copy);
        }
        LineOp::Delete => {
            let end = (b + 1).min(data.len());
            data.drain(a..end);
        }
        LineOp::Swap => {
            let (c, d) = *rng.pick(&spans);
            if (c, d) != (a, b) {
                let other = data[c..d].to_vec();
                // Replace the later span first so the earlier offsets stay valid.
                let ((x0, x1, xv), (y0, y1, yv)) = if a < c { ((c, d, line), (a, b, other)) } else { ((a, b, other), (c, d, line)) };
                data.splice(x0..x1, xv);
                data.splice(y0..y1, yv);
            }
        }
    }
}

fn insert_line(rng: &mut Rng, data: &mut Vec<u8>, line: &[u8]) {
    let mut starts: Vec<usize> = line_spans(data).iter().map(|s| s.0).collect();
    starts.push(data.len());
    let at = *rng.pick(&starts);
    let mut text = line.to_vec();
    text.push(b'\n');
    if at == data.len() && !data.is_empty() && data[at - 1] != b'\n' {
        text.insert(0, b'\n');
    }
    data.splice(at..at, text);
}

/// Copies a run of 1–8 lines up to 200 times (finds superlinear blow-ups).
fn repeat_lines(rng: &mut Rng, data: &mut Vec<u8>) {
    let spans = line_spans(data);
    if spans.is_empty() {
        return;
    }
    let first = rng.below(spans.len());
    let last = (first + rng.below(8)).min(spans.len() - 1);
    let (a, b) = (spans[first].0, (spans[last].1 + 1).min(data.len()));
    let mut block = data[a..b].to_vec();
    if block.last() != Some(&b'\n') {
        block.push(b'\n');
    }
    let times = 1 + rng.below(200);
    let copies: Vec<u8> = std::iter::repeat_n(block, times).flatten().collect();
    data.splice(b..b, copies);
}

/// Spans of tokens: runs of bytes between separators (whitespace, commas, `=`, brackets).
fn token_spans(data: &[u8]) -> Vec<(usize, usize)> {
    let sep = |b: u8| b.is_ascii_whitespace() || b",=[]{}()\"<>".contains(&b);
    let mut spans = Vec::new();
    let mut start = None;
    for (i, &b) in data.iter().enumerate() {
        match (sep(b), start) {
            (true, Some(s)) => {
                spans.push((s, i));
                start = None;
            }
            (false, None) => start = Some(i),
            _ => {}
        }
    }
    if let Some(s) = start {
        spans.push((s, data.len()));
    }
    spans
}

fn replace_token(rng: &mut Rng, data: &mut Vec<u8>, with: &[u8]) {
    let spans = token_spans(data);
    if spans.is_empty() {
        data.extend_from_slice(with);
        return;
    }
    let (a, b) = *rng.pick(&spans);
    data.splice(a..b, with.iter().copied());
}

/// Changes a numeric token by a small amount, a sign or a power of ten.
fn numeric_tweak(rng: &mut Rng, data: &mut Vec<u8>) {
    let numeric: Vec<(usize, usize)> = token_spans(data).into_iter().filter(|&(a, b)| std::str::from_utf8(&data[a..b]).is_ok_and(|t| t.parse::<f64>().is_ok())).collect();
    if numeric.is_empty() {
        return;
    }
    let (a, b) = *rng.pick(&numeric);
    let value: f64 = std::str::from_utf8(&data[a..b]).ok().and_then(|t| t.parse().ok()).unwrap_or(0.0);
    let new = match rng.below(6) {
        0 => format!("{}", (value as i64).wrapping_add(1)),
        1 => format!("{}", (value as i64).wrapping_sub(1)),
        2 => format!("{}", -value),
        3 => format!("{:e}", value * 10f64.powi(rng.below(40) as i32 - 20)),
        4 => format!("{}", value + 1e-12 * value.abs()),
        _ => format!("{}", rng.below(10)),
    };
    data.splice(a..b, new.into_bytes());
}

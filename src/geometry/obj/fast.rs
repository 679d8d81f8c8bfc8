//! A parallel reader of OBJ text that gives exactly what tobj gives (with the options
//! [`super::parse`] uses), or declines.
//!
//! The file is cut at line ends into chunks parsed on all threads (`v`, `vn`, `vt` and `f`/`l`
//! lines into per-chunk arrays; `o`, `g`, `usemtl` and `mtllib` kept as events with the
//! counts at that line); the events are then walked in file order, as tobj walks the lines, to
//! cut the face stream into tobj's models; each model's vertices are numbered in order of
//! first use, as tobj's per-model index maps number them.
//!
//! It reads the subset real meshes are written in. Anything outside it, and anything tobj
//! would reject, makes it decline (`None`), and tobj reads the file instead, so a result
//! and an error are always tobj's: a `v` with a fourth number (a `w` or a colour), a face
//! index of 0, a relative `vt` index, a `usemtl` without a name, a face with no vertices, a
//! `vt` with fewer than two numbers, any number that does not parse, any index out of range
//! when its model ends.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::DVec3;

use super::Assembly;

/// Chunks smaller than this are not worth a thread.
pub(super) const CHUNK_BYTES: usize = 1 << 21;

/// How many corners ahead the numbering asks the memory for its entries.
const PREFETCH_AHEAD: usize = 24;

/// A face corner with no `vn` (or no `vt`).
const MISSING: u32 = u32::MAX;

/// What tobj's `load_obj_buf` returns for the materials: its merged MTL materials, or the
/// error of the last `mtllib` that failed when none loaded.
pub(super) type MtlResult = Result<Vec<tobj::Material>, tobj::LoadError>;

/// The counts in a chunk at one line (before it).
#[derive(Clone, Copy, Debug, Default)]
struct Mark {
    /// Corners (three per triangle) so far.
    corners: usize,
    /// Faces so far, points and lines included (tobj ends a model only if it has faces).
    faces: usize,
    pos: usize,
    nrm: usize,
    tex: usize,
}

#[derive(Debug)]
enum EventKind<'a> {
    /// `o` or `g`: a new model if the current one has faces.
    Group,
    /// `usemtl NAME` (the name as tobj takes it).
    Usemtl(&'a str),
    /// `mtllib PATH` (the path as tobj takes it).
    Mtllib(&'a str),
}

#[derive(Debug)]
struct Event<'a> {
    kind: EventKind<'a>,
    at: Mark,
    /// The largest `vt` index (0-based) used since the previous event of the chunk, or -1.
    vt_max_before: i64,
}

/// One chunk's lines, parsed.
#[derive(Debug, Default)]
struct Chunk<'a> {
    pos: Vec<[f64; 3]>,
    nrm: Vec<[f64; 3]>,
    tex: usize,
    /// Per corner, the position index: absolute (0-based), or for a relative (negative)
    /// index, resolved against this chunk's count and listed in `fix_v`.
    v: Vec<u32>,
    /// Per corner, the `vn` index as `v`'s, or [`MISSING`].
    vn: Vec<u32>,
    /// Corners whose index is relative: (corner, chunk-local index, possibly negative).
    fix_v: Vec<(usize, i64)>,
    fix_vn: Vec<(usize, i64)>,
    faces: usize,
    events: Vec<Event<'a>>,
    /// The largest `vt` index used after the last event, or -1.
    vt_max_tail: i64,
}

/// A model as tobj makes it: a run of corners, its material, and the counts when it ended
/// (the arrays tobj checks its indices against).
#[derive(Debug)]
struct Model {
    /// Global corner range.
    corners: std::ops::Range<usize>,
    material_id: Option<usize>,
    pos: usize,
    nrm: usize,
    tex: usize,
    vt_max: i64,
}

/// The file parsed and cut into models, before the vertices are gathered.
struct Plan<'a> {
    chunks: Vec<Chunk<'a>>,
    models: Vec<Model>,
}

/// Why the reader declines (never shown: tobj then reads the file).
struct Decline;

type R<T> = Result<T, Decline>;

/// Reads `text` as tobj would into an [`Assembly`], with the materials as tobj returns
/// them; `None` if tobj must read it.
pub(super) fn read(
    text: &str,
    chunk_bytes: usize,
    load_mtl: impl Fn(&Path) -> tobj::MTLLoadResult,
) -> Option<(Assembly, MtlResult)> {
    let (plan, mtl) = plan(text, chunk_bytes, load_mtl)?;
    let mut asm = Assembly::new();
    plan.gather(mtl.as_deref().unwrap_or_default(), &mut asm)
        .ok()?;
    Some((asm, mtl))
}

/// Parses `text` on all threads and cuts it into tobj's models, loading each `mtllib` with
/// `load_mtl` in file order as tobj does (the materials returned as tobj returns them);
/// `None` if tobj must read it.
fn plan<'a>(
    text: &'a str,
    chunk_bytes: usize,
    load_mtl: impl Fn(&Path) -> tobj::MTLLoadResult,
) -> Option<(Plan<'a>, MtlResult)> {
    use rayon::prelude::*;
    let pieces = split(text, chunk_bytes);
    let chunks: Vec<Chunk<'a>> = pieces
        .into_par_iter()
        .map(parse_chunk)
        .collect::<R<Vec<_>>>()
        .ok()?;
    let mut plan = Plan {
        chunks,
        models: Vec::new(),
    };
    plan.resolve_relative().ok()?;
    let mtl = plan.cut_models(load_mtl);
    Some((plan, mtl))
}

/// `text` cut after the first `\n` past every `chunk` bytes.
fn split(text: &str, chunk: usize) -> Vec<&str> {
    let mut out = Vec::new();
    let mut rest = text;
    while rest.len() > chunk {
        let cut = match rest.as_bytes()[chunk..].iter().position(|&b| b == b'\n') {
            Some(i) => chunk + i + 1,
            None => rest.len(),
        };
        let (a, b) = rest.split_at(cut);
        out.push(a);
        rest = b;
    }
    if !rest.is_empty() || out.is_empty() {
        out.push(rest);
    }
    out
}

/// Is `b` white space as `str::split_whitespace` has it, for an ASCII byte?
fn is_space(b: u8) -> bool {
    matches!(b, b'\t' | b'\n' | 0x0b | 0x0c | b'\r' | b' ')
}

/// Three numbers, as tobj's `parse_floatn(…, 3)` takes them (the standard library's f64
/// parse: tobj's `FromStr` with its `use_f64` feature, which Cargo.toml turns on).
fn float3<'a>(w: &mut impl Iterator<Item = &'a str>) -> R<[f64; 3]> {
    let mut f = || -> R<f64> { w.next().ok_or(Decline)?.parse().map_err(|_| Decline) };
    Ok([f()?, f()?, f()?])
}

/// An index as `isize::from_str` reads it (optional sign, decimal digits), or a decline.
fn index(b: &[u8]) -> R<i64> {
    let (neg, digits) = match b.first() {
        Some(b'-') => (true, &b[1..]),
        Some(b'+') => (false, &b[1..]),
        _ => (false, b),
    };
    if digits.is_empty() || digits.len() > 12 {
        return Err(Decline);
    }
    let mut x = 0i64;
    for &d in digits {
        if !d.is_ascii_digit() {
            return Err(Decline);
        }
        x = x * 10 + (d - b'0') as i64;
    }
    Ok(if neg { -x } else { x })
}

/// A face corner's three slots (`v/vt/vn`) as tobj's `VertexIndices::parse` splits them at
/// `/`: empty slots missing, a fourth non-empty slot an error; each index as written.
fn corner(s: &str) -> R<[Option<i64>; 3]> {
    let b = s.as_bytes();
    let mut out = [None; 3];
    let (mut slot, mut i) = (0, 0);
    loop {
        let start = i;
        while i < b.len() && b[i] != b'/' {
            i += 1;
        }
        if i > start {
            *out.get_mut(slot).ok_or(Decline)? = Some(index(&b[start..i])?);
        }
        if i == b.len() {
            return Ok(out);
        }
        i += 1;
        slot += 1;
    }
}

impl<'a> Chunk<'a> {
    fn mark(&self) -> Mark {
        Mark {
            corners: self.v.len(),
            faces: self.faces,
            pos: self.pos.len(),
            nrm: self.nrm.len(),
            tex: self.tex,
        }
    }

    fn event(&mut self, kind: EventKind<'a>) {
        let at = self.mark();
        let vt_max_before = std::mem::replace(&mut self.vt_max_tail, -1);
        self.events.push(Event {
            kind,
            at,
            vt_max_before,
        });
    }

    /// One corner's indices: 0-based, relative ones resolved against this chunk's counts and
    /// listed for the chunk's offset to be added.
    fn push_corner(&mut self, c: &[Option<i64>; 3]) -> R<()> {
        let at = self.v.len();
        let slot = |x: i64, count: usize, fix: &mut Vec<(usize, i64)>| -> R<u32> {
            match x {
                0 => Err(Decline),
                x if x > 0 => u32::try_from(x - 1)
                    .ok()
                    .filter(|&i| i != MISSING)
                    .ok_or(Decline),
                x => {
                    fix.push((at, count as i64 + x));
                    Ok(0)
                }
            }
        };
        let v = slot(c[0].ok_or(Decline)?, self.pos.len(), &mut self.fix_v)?;
        let vn = match c[2] {
            Some(x) => slot(x, self.nrm.len(), &mut self.fix_vn)?,
            None => MISSING,
        };
        if let Some(t) = c[1] {
            if t <= 0 {
                return Err(Decline);
            }
            self.vt_max_tail = self.vt_max_tail.max(t - 1);
        }
        self.v.push(v);
        self.vn.push(vn);
        Ok(())
    }

    /// An `f` or `l` line's references (tobj reads both as faces): fan triangles
    /// `(0, k, k+1)` for three or more, nothing for a point or a line (ignored, but counted
    /// as a face).
    fn face(&mut self, w: impl Iterator<Item = &'a str>) -> R<()> {
        let mut refs = Refs::default();
        for word in w {
            refs.push(corner(word)?);
        }
        let r = refs.as_slice();
        match r.len() {
            0 => return Err(Decline),
            1 | 2 => {}
            n => {
                for k in 1..n - 1 {
                    self.push_corner(&r[0])?;
                    self.push_corner(&r[k])?;
                    self.push_corner(&r[k + 1])?;
                }
            }
        }
        self.faces += 1;
        Ok(())
    }

    /// One line (without its `\n` or `\r\n`) of a chunk that is not all ASCII, as tobj's
    /// `parse_obj_line` reads it: the byte cursor for an ASCII line (a chunk of one line),
    /// the standard library's Unicode white space for the rest.
    fn line(&mut self, line: &'a str) -> R<()> {
        if line.is_ascii() {
            self.words(&mut Cursor { s: line, i: 0 }, || line)
        } else {
            self.words(&mut line.split_whitespace(), || line)
        }
    }

    /// A line's words as tobj's `parse_obj_line` reads them (`line`: the whole line, which
    /// `usemtl` and `mtllib` cut at the first space as tobj does).
    fn words(
        &mut self,
        w: &mut impl Iterator<Item = &'a str>,
        line: impl FnOnce() -> &'a str,
    ) -> R<()> {
        match w.next() {
            None | Some("#") => {}
            Some("v") => {
                self.pos.push(float3(w)?);
                // a `w` or a colour: tobj's rules for them are not copied here
                if w.next().is_some() {
                    return Err(Decline);
                }
            }
            Some("vn") => self.nrm.push(float3(w)?),
            Some("vt") => {
                for _ in 0..2 {
                    w.next()
                        .ok_or(Decline)?
                        .parse::<f64>()
                        .map_err(|_| Decline)?;
                }
                self.tex += 1;
            }
            Some("f" | "l") => self.face(w)?,
            Some("o" | "g") => self.event(EventKind::Group),
            Some("usemtl") => {
                let name = line().split_once(' ').unwrap_or_default().1.trim();
                if name.is_empty() {
                    return Err(Decline);
                }
                self.event(EventKind::Usemtl(name));
            }
            Some("mtllib") => {
                let lib = line().split_once(' ').unwrap_or_default().1.trim();
                self.event(EventKind::Mtllib(lib));
            }
            Some(_) => {}
        }
        Ok(())
    }
}

/// A face's references: up to 8 inline (no allocation for the usual triangles and quads),
/// more on the heap.
#[derive(Default)]
struct Refs {
    inline: [[Option<i64>; 3]; 8],
    n: usize,
    heap: Vec<[Option<i64>; 3]>,
}

impl Refs {
    fn push(&mut self, r: [Option<i64>; 3]) {
        if self.n < 8 {
            self.inline[self.n] = r;
        } else {
            if self.n == 8 {
                self.heap.extend_from_slice(&self.inline);
            }
            self.heap.push(r);
        }
        self.n += 1;
    }

    fn as_slice(&self) -> &[[Option<i64>; 3]] {
        if self.n <= 8 {
            &self.inline[..self.n]
        } else {
            &self.heap
        }
    }
}

/// Parses one chunk of whole lines.
fn parse_chunk(text: &str) -> R<Chunk<'_>> {
    let mut c = Chunk {
        vt_max_tail: -1,
        ..Chunk::default()
    };
    // sized from the text: a `v` line is about 30 bytes, a triangle's `f` about 25
    c.pos.reserve(text.len() / 64);
    c.v.reserve(text.len() / 16);
    c.vn.reserve(text.len() / 16);
    // one check for the chunk: nearly every OBJ is ASCII throughout
    if text.is_ascii() {
        let mut cur = Cursor { s: text, i: 0 };
        while cur.i < text.len() {
            let start = cur.i;
            c.words(&mut cur, || cur_line(text, start))?;
            cur.next_line();
        }
    } else {
        for line in text.split_terminator('\n') {
            let line = line.strip_suffix('\r').unwrap_or(line);
            c.line(line)?;
        }
    }
    Ok(c)
}

/// The line of ASCII `text` that starts at `start`, without its `\n` or `\r\n`.
fn cur_line(text: &str, start: usize) -> &str {
    let rest = &text[start..];
    let line = rest.split('\n').next().unwrap_or_default();
    line.strip_suffix('\r').unwrap_or(line)
}

/// A cursor over ASCII text that gives the words of the current line (`None` at its end,
/// as `split_whitespace` on the line would) without cutting the text into lines first.
struct Cursor<'a> {
    s: &'a str,
    i: usize,
}

impl<'a> Cursor<'a> {
    /// Past the current line's `\n`.
    fn next_line(&mut self) {
        let b = self.s.as_bytes();
        match b[self.i..].iter().position(|&c| c == b'\n') {
            Some(k) => self.i += k + 1,
            None => self.i = b.len(),
        }
    }
}

impl<'a> Iterator for Cursor<'a> {
    type Item = &'a str;
    fn next(&mut self) -> Option<&'a str> {
        let b = self.s.as_bytes();
        let mut k = self.i;
        while k < b.len() && b[k] != b'\n' && is_space(b[k]) {
            k += 1;
        }
        let start = k;
        while k < b.len() && !is_space(b[k]) {
            k += 1;
        }
        self.i = k;
        // cut at ASCII bytes: char boundaries
        (k > start).then(|| self.s.get(start..k)).flatten()
    }
}

impl Plan<'_> {
    /// Adds each chunk's offsets to its relative indices (tobj resolves `-k` against the
    /// count of the whole file so far).
    fn resolve_relative(&mut self) -> R<()> {
        let (mut pos, mut nrm) = (0i64, 0i64);
        for c in &mut self.chunks {
            for (list, base, out) in [(&c.fix_v, pos, &mut c.v), (&c.fix_vn, nrm, &mut c.vn)] {
                for &(at, local) in list {
                    out[at] = u32::try_from(base + local)
                        .ok()
                        .filter(|&i| i != MISSING)
                        .ok_or(Decline)?;
                }
            }
            pos += c.pos.len() as i64;
            nrm += c.nrm.len() as i64;
        }
        Ok(())
    }

    /// Walks the events in file order as tobj walks the lines: a model ends at an `o`/`g`
    /// (if it has faces), at a `usemtl` that changes the material (if it has faces) and at
    /// the end of the file (always); each `mtllib` is loaded where it stands. Returns the
    /// materials as tobj would.
    fn cut_models(&mut self, load_mtl: impl Fn(&Path) -> tobj::MTLLoadResult) -> MtlResult {
        let mut mats = Materials::default();
        let mut mat_id: Option<usize> = None;
        let mut base = Mark::default();
        let mut start = Mark::default();
        let mut vt_max = -1i64;
        let mut models = Vec::new();
        let global = |base: &Mark, at: &Mark| Mark {
            corners: base.corners + at.corners,
            faces: base.faces + at.faces,
            pos: base.pos + at.pos,
            nrm: base.nrm + at.nrm,
            tex: base.tex + at.tex,
        };
        let mut pop = |at: Mark, start: &mut Mark, vt_max: &mut i64, mat_id: Option<usize>| {
            models.push(Model {
                corners: start.corners..at.corners,
                material_id: mat_id,
                pos: at.pos,
                nrm: at.nrm,
                tex: at.tex,
                vt_max: *vt_max,
            });
            *start = at;
            *vt_max = -1;
        };
        for c in &self.chunks {
            for e in &c.events {
                vt_max = vt_max.max(e.vt_max_before);
                let at = global(&base, &e.at);
                let has_faces = at.faces > start.faces;
                match e.kind {
                    EventKind::Group => {
                        if has_faces {
                            pop(at, &mut start, &mut vt_max, mat_id);
                        }
                    }
                    EventKind::Usemtl(name) => {
                        let new = mats.map.get(name).copied();
                        if mat_id != new && has_faces {
                            pop(at, &mut start, &mut vt_max, mat_id);
                        }
                        mat_id = new;
                    }
                    EventKind::Mtllib(lib) => mats.merge(load_mtl(&PathBuf::from(lib))),
                }
            }
            vt_max = vt_max.max(c.vt_max_tail);
            base = global(&base, &c.mark());
        }
        pop(base, &mut start, &mut vt_max, mat_id);
        self.models = models;
        mats.into_result()
    }

    /// Gathers each model's vertices in order of first use (tobj's per-model index maps)
    /// into `out`, checking every index against the counts when its model ended (out of
    /// range: tobj's error, so a decline).
    fn gather(self, mtl: &[tobj::Material], out: &mut Assembly) -> R<()> {
        let Plan { chunks, models, .. } = self;
        let pos: Vec<[f64; 3]> = concat(chunks.iter().map(|c| &c.pos[..]));
        let nrm: Vec<[f64; 3]> = concat(chunks.iter().map(|c| &c.nrm[..]));
        let corners = Corners::new(&chunks);
        let total = corners.len() / 3;
        let mesh = &mut out.data.mesh;
        mesh.positions.reserve_exact(pos.len());
        mesh.triangles.reserve_exact(total);
        mesh.material_ids.reserve_exact(total);
        if !nrm.is_empty() {
            out.normals.reserve_exact(nrm.len());
            out.normal_triangles.reserve_exact(total);
        }
        let mut seen = Numbering::new(pos.len());
        let mut seen_n = Numbering::new(nrm.len());
        let mut order = Vec::new();
        for (k, m) in models.iter().enumerate() {
            let slot = out.slot(m.material_id, mtl);
            if m.tex > 0 && m.vt_max >= m.tex as i64 {
                return Err(Decline);
            }
            let stamp = k as u32 + 1;
            let base = out.data.mesh.positions.len() as u32;
            let mut tri = [0u32; 3];
            // the numbering first, the positions fetched after in parallel: the fetches are
            // cache misses, independent once the order is known
            order.clear();
            let mut i = 0;
            for (vs, _) in corners.slices(m.corners.clone()) {
                for (j, &v) in vs.iter().enumerate() {
                    // the lookups are cache misses in a file's order: asked for ahead
                    if let Some(&ahead) = vs.get(j + PREFETCH_AHEAD) {
                        seen.prefetch(ahead);
                    }
                    if v as usize >= m.pos {
                        return Err(Decline);
                    }
                    let (local, new) = seen.number(v, stamp);
                    if new {
                        order.push(v);
                    }
                    tri[i] = base + local;
                    i += 1;
                    if i == 3 {
                        i = 0;
                        out.data.mesh.triangles.push(tri);
                        out.data.mesh.material_ids.push(slot);
                    }
                }
            }
            fetch(&mut out.data.mesh.positions, &order, &pos);
            if m.nrm > 0 {
                gather_normals(&corners, m, stamp, &nrm, &mut seen_n, out)?;
            } else if !m.corners.is_empty() {
                out.all_normals = false;
            }
        }
        Ok(())
    }
}

/// A model's `vn` corners as tobj's `add_vertex_multi_index` takes them: numbered in order
/// of first use; a corner without one takes the previous corner's (the model's first such
/// corner takes the file's first normal, tobj's stopgap).
fn gather_normals(
    corners: &Corners,
    m: &Model,
    stamp: u32,
    nrm: &[[f64; 3]],
    seen: &mut Numbering,
    out: &mut Assembly,
) -> R<()> {
    let nbase = out.normals.len() as u32;
    let mut order = Vec::new();
    let mut last: Option<u32> = None;
    let mut tri = [0u32; 3];
    let mut i = 0;
    for vn in corners
        .slices(m.corners.clone())
        .flat_map(|(_, n)| n.iter().copied())
    {
        let local = if vn == MISSING {
            match last {
                Some(l) => l,
                None => {
                    // tobj pushes normal 0 and maps index 0 to it
                    let (l, new) = seen.number(0, stamp);
                    if new {
                        order.push(0);
                    }
                    l
                }
            }
        } else {
            if vn as usize >= m.nrm {
                return Err(Decline);
            }
            let (l, new) = seen.number(vn, stamp);
            if new {
                order.push(vn);
            }
            l
        };
        last = Some(local);
        tri[i] = nbase + local;
        i += 1;
        if i == 3 {
            i = 0;
            out.normal_triangles.push(tri);
        }
    }
    fetch(&mut out.normals, &order, nrm);
    Ok(())
}

/// Appends `from[i]` for each `i` of `order`, on all threads.
fn fetch(to: &mut Vec<DVec3>, order: &[u32], from: &[[f64; 3]]) {
    use rayon::prelude::*;
    to.par_extend(
        order
            .par_iter()
            .with_min_len(1 << 14)
            .map(|&i| DVec3::from_array(from[i as usize])),
    );
}

fn concat<'a>(parts: impl Iterator<Item = &'a [[f64; 3]]> + Clone) -> Vec<[f64; 3]> {
    let mut v = Vec::with_capacity(parts.clone().map(<[_]>::len).sum());
    for p in parts {
        v.extend_from_slice(p);
    }
    v
}

/// The corners of all chunks as one sequence, without copying them.
struct Corners<'c, 'a> {
    chunks: &'c [Chunk<'a>],
    /// Global index of each chunk's first corner.
    starts: Vec<usize>,
}

impl<'c, 'a> Corners<'c, 'a> {
    fn new(chunks: &'c [Chunk<'a>]) -> Self {
        let mut starts = Vec::with_capacity(chunks.len() + 1);
        let mut n = 0;
        for c in chunks {
            starts.push(n);
            n += c.v.len();
        }
        starts.push(n);
        Corners { chunks, starts }
    }

    fn len(&self) -> usize {
        *self.starts.last().unwrap_or(&0)
    }

    /// The global corners `r` as the chunks hold them: slices of `v` and of `vn`, in order.
    fn slices(&self, r: std::ops::Range<usize>) -> impl Iterator<Item = (&[u32], &[u32])> + '_ {
        self.chunks
            .iter()
            .zip(self.starts.windows(2))
            .filter(move |(_, s)| s[1] > r.start && s[0] < r.end)
            .map(move |(c, s)| {
                let (a, b) = (r.start.max(s[0]) - s[0], r.end.min(s[1]) - s[0]);
                (&c.v[a..b], &c.vn[a..b])
            })
    }
}

/// Numbers indices in order of first use within a model (stamp `stamp`), as a hash map
/// per model would, in one flat array (the stamp and the number side by side: one cache
/// line a lookup).
struct Numbering {
    entries: Vec<[u32; 2]>,
    next: u32,
    current: u32,
}

impl Numbering {
    fn new(n: usize) -> Self {
        Numbering {
            entries: vec![[0; 2]; n],
            next: 0,
            current: 0,
        }
    }

    /// Asks the memory for index `i`'s entry (no effect where the CPU has no such hint).
    #[inline(always)]
    fn prefetch(&self, i: u32) {
        if let Some(e) = self.entries.get(i as usize) {
            crate::simd::prefetch(e);
        }
    }

    /// The model-local number of index `i`, and whether it is new.
    fn number(&mut self, i: u32, stamp: u32) -> (u32, bool) {
        if stamp != self.current {
            self.current = stamp;
            self.next = 0;
        }
        let e = &mut self.entries[i as usize];
        if e[0] == stamp {
            (e[1], false)
        } else {
            *e = [stamp, self.next];
            self.next += 1;
            (e[1], true)
        }
    }
}

/// tobj's material list while reading: libraries merged in order, names mapped to their
/// latest index, the last library's error kept.
#[derive(Default)]
struct Materials {
    list: Vec<tobj::Material>,
    map: HashMap<String, usize>,
    err: Option<tobj::LoadError>,
}

impl Materials {
    fn merge(&mut self, r: tobj::MTLLoadResult) {
        match r {
            Ok((mats, map)) => {
                let offset = self.list.len();
                self.list.extend(mats);
                for (name, i) in map {
                    self.map.insert(name, i + offset);
                }
            }
            Err(e) => self.err = Some(e),
        }
    }

    fn into_result(self) -> MtlResult {
        match (self.list.is_empty(), self.err) {
            (false, _) | (true, None) => Ok(self.list),
            (true, Some(e)) => Err(e),
        }
    }
}

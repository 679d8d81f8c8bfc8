//! Stanford PLY in: ASCII, binary little- and big-endian (the format of the Stanford scans
//! and of what Blender, MeshLab and Open3D write).
//!
//! What is read: the `vertex` element's `x`, `y`, `z` (any scalar type, as f64), its `nx`,
//! `ny`, `nz` when all three are there (the source's own normals), and the `face` element's
//! list of vertex indices (`vertex_indices` or `vertex_index`), polygons fan-split as the OBJ
//! reader splits them, the vertices numbered by first use as the OBJ reader numbers them.
//! Every other element and property (colours, texture coordinates,
//! edges, a scanner's confidence) is skipped by its declared type. Every count is checked
//! against the bytes that follow the header before anything is sized by it, and every
//! error names the file and the header line, or the element record, where it is.
//!
//! The body is decoded on every core: binary records of a fixed size (vertices; faces when
//! every face is a triangle with a one-byte count, as the scans are) by ranges of records,
//! ASCII records by ranges of lines (cut at line ends, numbered by a count of the lines before
//! each range). The result does not depend on the thread count: each record is decoded
//! alone, and the ranges are joined in file order.

use std::path::Path;

use glam::DVec3;
use rayon::prelude::*;

use super::SourceMesh;
use super::obj::{ObjData, ObjError};

/// How the body is encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Ascii,
    Little,
    Big,
}

/// A property's scalar type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(word: &str) -> Option<Scalar> {
        Some(match word {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }

    /// The value at the start of `b` (at least `size()` bytes), exactly, as f64.
    #[inline]
    fn read(self, b: &[u8], format: Format) -> f64 {
        macro_rules! get {
            ($t:ty, $n:expr) => {{
                let a: [u8; $n] = b[..$n].try_into().expect("sized");
                match format {
                    Format::Big => <$t>::from_be_bytes(a),
                    _ => <$t>::from_le_bytes(a),
                }
            }};
        }
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => get!(i16, 2) as f64,
            Scalar::U16 => get!(u16, 2) as f64,
            Scalar::I32 => get!(i32, 4) as f64,
            Scalar::U32 => get!(u32, 4) as f64,
            Scalar::F32 => get!(f32, 4) as f64,
            Scalar::F64 => get!(f64, 8),
        }
    }
}

/// One property of an element.
#[derive(Clone, Debug)]
enum Property {
    Scalar(String, Scalar),
    /// A list: the count's type, the items' type.
    List(String, Scalar, Scalar),
}

impl Property {
    fn name(&self) -> &str {
        match self {
            Property::Scalar(n, _) | Property::List(n, _, _) => n,
        }
    }
}

/// One element of the header.
#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
    /// Its header line (1-based), for messages.
    line: usize,
}

impl Element {
    /// Bytes per record when every property is a scalar (binary).
    fn fixed_size(&self) -> Option<usize> {
        self.properties
            .iter()
            .map(|p| match p {
                Property::Scalar(_, s) => Some(s.size()),
                Property::List(..) => None,
            })
            .sum()
    }

    /// The fewest bytes a record can take (a list counts as its count alone; ASCII: one
    /// character and a line end per value, the count).
    fn min_size(&self, format: Format) -> usize {
        self.properties
            .iter()
            .map(|p| match (p, format) {
                (_, Format::Ascii) => 2,
                (Property::Scalar(_, s), _) => s.size(),
                (Property::List(_, c, _), _) => c.size(),
            })
            .sum()
    }

    fn find(&self, name: &str) -> Option<usize> {
        self.properties.iter().position(|p| p.name() == name)
    }
}

/// The parsed header.
struct Header {
    format: Format,
    elements: Vec<Element>,
    /// Where the body starts.
    body: usize,
    /// The body's first line number (ASCII).
    body_line: usize,
}

/// Which properties of `vertex` and `face` are read.
struct Layout {
    vertex: usize,
    xyz: [usize; 3],
    normal: Option<[usize; 3]>,
    face: Option<(usize, usize)>,
}

/// Reads the PLY file at `path`.
pub fn load(path: &Path) -> Result<ObjData, ObjError> {
    let (data, read) =
        crate::inputs::read_then(path, |bytes| parse(bytes, path)).map_err(|e| ObjError {
            path: path.to_owned(),
            line: None,
            message: format!("cannot read the PLY file: {e}"),
        })?;
    let mut data = data?;
    data.inputs.push(read);
    Ok(data)
}

/// True for a path whose extension says PLY.
pub fn is_ply(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("ply"))
}

/// Reads a PLY file's bytes (`path` names it in errors).
pub fn parse(bytes: &[u8], path: &Path) -> Result<ObjData, ObjError> {
    let err = |line: Option<usize>, message: String| ObjError {
        path: path.to_owned(),
        line,
        message,
    };
    let h = header(bytes).map_err(|(line, m)| err(Some(line), m))?;
    let layout = layout(&h).map_err(|(line, m)| err(Some(line), m))?;
    let body = &bytes[h.body..];
    // every count against the bytes there are, before any of them sizes an array
    let mut least: u128 = 0;
    for e in &h.elements {
        least += e.count as u128 * e.min_size(h.format) as u128;
    }
    if least > body.len() as u128 {
        return Err(err(
            None,
            format!(
                "the header declares records of at least {least} bytes but {} follow it (a \
                 truncated file, or counts that are not the file's)",
                body.len()
            ),
        ));
    }
    let mut positions = Vec::new();
    let mut normals = None;
    let mut triangles = Vec::new();
    let mut at = 0usize;
    let mut line = h.body_line;
    for (k, e) in h.elements.iter().enumerate() {
        let records = Records {
            element: e,
            format: h.format,
            path,
        };
        let (used, lines) = if k == layout.vertex {
            let (p, n, used, lines) = records.vertices(&body[at..], line, &layout)?;
            positions = p;
            normals = n;
            (used, lines)
        } else if let Some((_, list)) = layout.face.filter(|&(f, _)| f == k) {
            let (t, used, lines) = records.faces(&body[at..], line, list)?;
            triangles = t;
            (used, lines)
        } else {
            records.skip(&body[at..], line)?
        };
        at += used;
        line += lines;
    }
    let n = positions.len();
    if let Some((i, t)) = triangles
        .iter()
        .enumerate()
        .find(|(_, t)| t.iter().any(|&v| v as usize >= n))
    {
        return Err(err(
            None,
            format!(
                "a face's triangle {i} uses vertex {} of {n}",
                t.iter().max().expect("three")
            ),
        ));
    }
    if positions.iter().any(|p: &DVec3| !p.is_finite()) {
        return Err(err(None, "a vertex position is not a finite number".into()));
    }
    if normals
        .as_ref()
        .is_some_and(|n: &Vec<DVec3>| n.iter().any(|v| !v.is_finite()))
    {
        return Err(err(None, "a vertex normal is not a finite number".into()));
    }
    if triangles.is_empty() {
        return Err(err(None, "the PLY has no faces (an empty mesh)".into()));
    }
    let (positions, normals) = number_by_first_use(&mut triangles, positions, normals);
    let material_ids = vec![0; triangles.len()];
    Ok(ObjData {
        mesh: SourceMesh {
            positions,
            normals,
            triangles,
            normal_triangles: None,
            material_ids,
        },
        materials: vec![None],
        warnings: Vec::new(),
        inputs: Default::default(),
        absent: Vec::new(),
    })
}

/// Renumbers the vertices by their first use in face order (as the OBJ reader and tobj
/// number them; a vertex no face uses is dropped). Why: a file's own vertex order can be far
/// from its faces' (a subdivided mesh lists each level's new vertices last), and building the
/// normals then reads them all over memory: the 5.2M-triangle icosphere's normals took 3×
/// as long in file order. The image does not change: a vertex's normal sums its faces in
/// face order whatever its number, and the triangles keep their order and corners.
fn number_by_first_use(
    triangles: &mut [[u32; 3]],
    positions: Vec<DVec3>,
    normals: Option<Vec<DVec3>>,
) -> (Vec<DVec3>, Option<Vec<DVec3>>) {
    let mut new_index = vec![u32::MAX; positions.len()];
    let mut order: Vec<u32> = Vec::with_capacity(positions.len());
    for t in triangles.iter_mut() {
        for v in t.iter_mut() {
            let slot = &mut new_index[*v as usize];
            if *slot == u32::MAX {
                *slot = order.len() as u32;
                order.push(*v);
            }
            *v = *slot;
        }
    }
    let pick = |a: &[DVec3]| order.par_iter().map(|&v| a[v as usize]).collect();
    (pick(&positions), normals.as_deref().map(pick))
}

type HeaderError = (usize, String);

/// The header, line by line (`\n` or `\r\n` ends a line).
fn header(bytes: &[u8]) -> Result<Header, HeaderError> {
    let mut at = 0;
    let mut n = 0;
    let mut next_line = || -> Option<(usize, &str)> {
        if at >= bytes.len() {
            return None;
        }
        let end = bytes[at..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |i| at + i);
        let raw = &bytes[at..end];
        at = (end + 1).min(bytes.len() + 1);
        n += 1;
        let text = std::str::from_utf8(raw).unwrap_or("\u{fffd}");
        Some((n, text.strip_suffix('\r').unwrap_or(text)))
    };
    match next_line() {
        Some((_, "ply")) => {}
        _ => return Err((1, "not a PLY file: the first line is not `ply`".into())),
    }
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let Some((ln, text)) = next_line() else {
            return Err((n, "the header has no `end_header` line".into()));
        };
        let mut w = text.split_ascii_whitespace();
        match w.next() {
            Some("end_header") => break,
            Some("comment" | "obj_info") | None => {}
            Some("format") => {
                format = Some(match (w.next(), w.next()) {
                    (Some("ascii"), Some("1.0")) => Format::Ascii,
                    (Some("binary_little_endian"), Some("1.0")) => Format::Little,
                    (Some("binary_big_endian"), Some("1.0")) => Format::Big,
                    _ => return Err((ln, format!("`{text}`: not a PLY 1.0 format"))),
                });
            }
            Some("element") => {
                let (Some(name), Some(count), None) = (w.next(), w.next(), w.next()) else {
                    return Err((ln, format!("`{text}`: expected `element NAME COUNT`")));
                };
                let count = count
                    .parse::<usize>()
                    .map_err(|_| (ln, format!("`{text}`: the count is not a whole number")))?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                    line: ln,
                });
            }
            Some("property") => {
                let Some(e) = elements.last_mut() else {
                    return Err((ln, "a property before any element".into()));
                };
                let words: Vec<&str> = w.collect();
                let ty = |s: &str| {
                    Scalar::parse(s).ok_or_else(|| (ln, format!("`{s}` is not a PLY type")))
                };
                let p = match words[..] {
                    ["list", c, t, name] => {
                        let count = ty(c)?;
                        if !count.is_integer() {
                            return Err((
                                ln,
                                format!("a list's count type `{c}` is not an integer"),
                            ));
                        }
                        Property::List(name.to_string(), count, ty(t)?)
                    }
                    [t, name] if t != "list" => Property::Scalar(name.to_string(), ty(t)?),
                    _ => {
                        return Err((
                            ln,
                            format!(
                                "`{text}`: expected `property TYPE NAME` or `property list COUNT-TYPE TYPE NAME`"
                            ),
                        ));
                    }
                };
                if e.find(p.name()).is_some() {
                    return Err((
                        ln,
                        format!("element `{}` has two properties `{}`", e.name, p.name()),
                    ));
                }
                e.properties.push(p);
            }
            Some(other) => return Err((ln, format!("`{other}` is not a PLY header keyword"))),
        }
    }
    let format = format.ok_or((1, "the header has no `format` line".to_string()))?;
    Ok(Header {
        format,
        elements,
        body: at.min(bytes.len()),
        body_line: n + 1,
    })
}

/// Finds the properties read, or says which is missing or of the wrong kind.
fn layout(h: &Header) -> Result<Layout, HeaderError> {
    let vertex = h
        .elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or((1, "the header has no `vertex` element".to_string()))?;
    let v = &h.elements[vertex];
    let scalar = |name: &str| -> Result<Option<usize>, HeaderError> {
        match v.find(name) {
            None => Ok(None),
            Some(i) => match v.properties[i] {
                Property::Scalar(..) => Ok(Some(i)),
                Property::List(..) => Err((v.line, format!("vertex property `{name}` is a list"))),
            },
        }
    };
    let mut xyz = [0; 3];
    for (k, name) in ["x", "y", "z"].into_iter().enumerate() {
        xyz[k] = scalar(name)?.ok_or_else(|| {
            (
                v.line,
                format!("the vertex element has no `{name}` property"),
            )
        })?;
    }
    let normal = match [scalar("nx")?, scalar("ny")?, scalar("nz")?] {
        [Some(a), Some(b), Some(c)] => Some([a, b, c]),
        _ => None,
    };
    let face = match h.elements.iter().position(|e| e.name == "face") {
        None => None,
        Some(f) => {
            let e = &h.elements[f];
            let i = e
                .find("vertex_indices")
                .or_else(|| e.find("vertex_index"))
                .ok_or((
                    e.line,
                    "the face element has no `vertex_indices` list".to_string(),
                ))?;
            match e.properties[i] {
                Property::List(_, _, t) if t.is_integer() => Some((f, i)),
                _ => {
                    return Err((
                        e.line,
                        "the face element's `vertex_indices` is not a list of integers".into(),
                    ));
                }
            }
        }
    };
    Ok(Layout {
        vertex,
        xyz,
        normal,
        face,
    })
}

/// The records of one element, decoded.
struct Records<'a> {
    element: &'a Element,
    format: Format,
    path: &'a Path,
}

/// Records per range decoded in parallel.
const RANGE: usize = 1 << 15;

impl Records<'_> {
    fn error(&self, record: usize, line: Option<usize>, why: &str) -> ObjError {
        ObjError {
            path: self.path.to_owned(),
            line,
            message: format!(
                "{} {record} (element `{}`): {why}",
                self.element.name, self.element.name
            ),
        }
    }

    /// Positions and (if read) normals; bytes and lines used.
    #[allow(clippy::type_complexity)]
    fn vertices(
        &self,
        body: &[u8],
        line: usize,
        l: &Layout,
    ) -> Result<(Vec<DVec3>, Option<Vec<DVec3>>, usize, usize), ObjError> {
        let pick = |v: &dyn Fn(usize) -> f64| {
            let p = DVec3::new(v(l.xyz[0]), v(l.xyz[1]), v(l.xyz[2]));
            let n = l.normal.map(|[a, b, c]| DVec3::new(v(a), v(b), v(c)));
            (p, n)
        };
        if self.format == Format::Ascii {
            // each range's positions and normals straight into its own arrays, joined in
            // parallel (a record list then an unzip copied every vertex twice more)
            type Acc = (Vec<DVec3>, Vec<DVec3>);
            let (parts, used, lines) =
                self.ascii_records(body, line, |values, acc: &mut Acc| {
                    let (p, n) = pick(&|i| values[i]);
                    acc.0.push(p);
                    acc.1.extend(n);
                    Ok(())
                })?;
            let (ps, ns): (Vec<Vec<DVec3>>, Vec<Vec<DVec3>>) = parts.into_iter().unzip();
            let p = join(ps);
            let n = l.normal.map(|_| join(ns));
            return Ok((p, n, used, lines));
        }
        let (pairs, used, lines) = self.scalar_records(body, pick)?;
        let (p, n): (Vec<DVec3>, Vec<Option<DVec3>>) = pairs.into_par_iter().unzip();
        let n = l
            .normal
            .map(|_| n.into_par_iter().map(|v| v.expect("read")).collect());
        Ok((p, n, used, lines))
    }

    /// Binary records of scalars only (a fixed size), each mapped by `f` from a getter of
    /// its properties by index; in parallel by ranges of records.
    fn scalar_records<T: Send>(
        &self,
        body: &[u8],
        f: impl Fn(&dyn Fn(usize) -> f64) -> T + Sync,
    ) -> Result<(Vec<T>, usize, usize), ObjError> {
        let e = self.element;
        debug_assert!(
            self.format != Format::Ascii,
            "ASCII vertices are read by `vertices`"
        );
        let Some(size) = e.fixed_size() else {
            // a list in the vertex element: decoded one record at a time
            let mut out = Vec::with_capacity(e.count);
            let mut at = 0;
            for r in 0..e.count {
                let (values, _lists, used) = self.binary_record(&body[at..], r)?;
                out.push(f(&|i| values[i]));
                at += used;
            }
            return Ok((out, at, 0));
        };
        let offsets: Vec<(usize, Scalar)> = e
            .properties
            .iter()
            .scan(0, |o, p| {
                let Property::Scalar(_, s) = p else {
                    unreachable!("fixed size")
                };
                let at = *o;
                *o += s.size();
                Some((at, *s))
            })
            .collect();
        let bytes = size * e.count;
        if bytes > body.len() {
            return Err(self.error(body.len() / size.max(1), None, "the file ends inside it"));
        }
        let format = self.format;
        let out = body[..bytes]
            .par_chunks(size.max(1) * RANGE)
            .flat_map_iter(|chunk| {
                chunk.chunks_exact(size.max(1)).map(|rec| {
                    f(&|i| {
                        let (o, s) = offsets[i];
                        s.read(&rec[o..], format)
                    })
                })
            })
            .collect();
        Ok((out, bytes, 0))
    }

    /// One binary record: its scalar values (lists: their count), its lists, its size.
    #[allow(clippy::type_complexity)]
    fn binary_record(
        &self,
        b: &[u8],
        record: usize,
    ) -> Result<(Vec<f64>, Vec<Vec<f64>>, usize), ObjError> {
        let mut at = 0;
        let mut values = Vec::with_capacity(self.element.properties.len());
        let mut lists = Vec::new();
        let short = || self.error(record, None, "the file ends inside it");
        for p in &self.element.properties {
            match *p {
                Property::Scalar(_, s) => {
                    let v = b.get(at..at + s.size()).ok_or_else(short)?;
                    values.push(s.read(v, self.format));
                    at += s.size();
                }
                Property::List(_, c, t) => {
                    let n = c.read(b.get(at..at + c.size()).ok_or_else(short)?, self.format);
                    at += c.size();
                    if n < 0.0 {
                        return Err(self.error(record, None, &format!("a list of {n} items")));
                    }
                    let n = n as usize;
                    let end = n
                        .checked_mul(t.size())
                        .and_then(|x| x.checked_add(at))
                        .filter(|&e| e <= b.len())
                        .ok_or_else(short)?;
                    lists.push(
                        b[at..end]
                            .chunks_exact(t.size())
                            .map(|x| t.read(x, self.format))
                            .collect(),
                    );
                    values.push(n as f64);
                    at = end;
                }
            }
        }
        Ok((values, lists, at))
    }

    /// ASCII records, one per non-blank line, each given to `f` with its values (a list's
    /// count, then its items, in place) and the accumulator of its range: parsed in
    /// parallel by ranges of lines. Returns the ranges' accumulators in file order, the
    /// bytes and the lines used.
    fn ascii_records<A: Default + Send>(
        &self,
        body: &[u8],
        first_line: usize,
        f: impl Fn(&[f64], &mut A) -> Result<(), String> + Sync,
    ) -> Result<(Vec<A>, usize, usize), ObjError> {
        let count = self.element.count;
        // the rest of the file cut at line ends into ranges, their records (non-blank lines)
        // and lines counted in parallel; the element ends in the range where the count is
        // reached (a sequential scan for it took a third of the read)
        let mut cuts = vec![0];
        let step = 1 << 21;
        while *cuts.last().expect("one") + step < body.len() {
            let from = cuts.last().expect("one") + step;
            match body[from..].iter().position(|&b| b == b'\n') {
                Some(i) => cuts.push(from + i + 1),
                None => break,
            }
        }
        cuts.push(body.len());
        let all: Vec<&[u8]> = cuts.windows(2).map(|w| &body[w[0]..w[1]]).collect();
        // counted a few ranges at a time until the element's count is reached, so that the
        // vertex element does not count the face element's lines too
        let mut counts: Vec<(usize, usize)> = Vec::with_capacity(all.len());
        let batch = 2 * rayon::current_num_threads().max(1);
        let mut counted = 0;
        while counts.len() < all.len() && counted < count {
            let next = &all[counts.len()..(counts.len() + batch).min(all.len())];
            let c: Vec<(usize, usize)> = next.par_iter().map(|r| count_lines(r)).collect();
            counted += c.iter().map(|x| x.0).sum::<usize>();
            counts.extend(c);
        }
        let mut ranges = Vec::new();
        let mut starts = Vec::new();
        let (mut rec, mut ln, mut end, mut lines) = (0, first_line, 0, 0);
        for (r, &(records, newlines)) in all.iter().zip(&counts) {
            if rec == count {
                break;
            }
            starts.push((rec, ln));
            if rec + records >= count {
                let (e, l) = nth_record_end(r, count - rec).expect("counted");
                ranges.push(&r[..e]);
                (end, lines, rec) = (end + e, lines + l, count);
                break;
            }
            ranges.push(*r);
            (rec, ln, end, lines) = (
                rec + records,
                ln + newlines,
                end + r.len(),
                lines + newlines,
            );
        }
        if rec < count {
            return Err(self.error(rec, None, "the file ends before it"));
        }
        let parts: Vec<Result<A, ObjError>> = ranges
            .par_iter()
            .zip(starts)
            .map(|(range, (mut rec, mut ln))| {
                let mut out = A::default();
                let mut values = Vec::new();
                for raw in range.split(|&b| b == b'\n') {
                    // blank as `count_lines` counts it: ASCII white space only (a line of
                    // Unicode spaces is a record, and not a number)
                    if !raw.iter().all(u8::is_ascii_whitespace) {
                        let line = std::str::from_utf8(raw).unwrap_or("\u{fffd}");
                        values.clear();
                        self.ascii_values(line, &mut values)
                            .map_err(|m| self.error(rec, Some(ln), &m))?;
                        f(&values, &mut out).map_err(|m| self.error(rec, Some(ln), &m))?;
                        rec += 1;
                    }
                    ln += 1;
                }
                Ok(out)
            })
            .collect();
        let out = parts.into_iter().collect::<Result<Vec<A>, _>>()?;
        Ok((out, end, lines))
    }

    /// An ASCII record's values, each word read as its property's declared type (a `float`
    /// as the nearest f32, as a binary file would hold it; an integer as a whole number in
    /// its type's range), a list's count before its items.
    fn ascii_values(&self, line: &str, values: &mut Vec<f64>) -> Result<(), String> {
        let mut words = line.split_ascii_whitespace();
        let props = &self.element.properties;
        let lists = props.iter().any(|p| matches!(p, Property::List(..)));
        let mut next = |values: &Vec<f64>, s: Scalar, remaining: usize| -> Result<f64, String> {
            let Some(w) = words.next() else {
                let want = values.len() + 1 + remaining;
                let least = if lists { "at least " } else { "" };
                return Err(format!(
                    "{} values where the header gives {least}{want}",
                    values.len()
                ));
            };
            ascii_word(w, s)
        };
        for (k, p) in props.iter().enumerate() {
            let remaining = props.len() - k - 1;
            match *p {
                Property::Scalar(_, s) => {
                    let v = next(values, s, remaining)?;
                    values.push(v);
                }
                Property::List(ref name, c, t) => {
                    let n = next(values, c, remaining)?;
                    if n < 0.0 {
                        return Err(format!("list `{name}` has {n} items"));
                    }
                    values.push(n);
                    for i in 0..n as usize {
                        let v = next(values, t, n as usize - i - 1 + remaining)?;
                        values.push(v);
                    }
                }
            }
        }
        match words.next() {
            Some(_) => Err(format!(
                "more than the {} values the header gives",
                values.len()
            )),
            None => Ok(()),
        }
    }

    /// Triangles of the face element (`list`: the index of its index list); bytes and lines
    /// used.
    fn faces(
        &self,
        body: &[u8],
        line: usize,
        list: usize,
    ) -> Result<(Vec<[u32; 3]>, usize, usize), ObjError> {
        let props = &self.element.properties;
        if self.format == Format::Ascii {
            let start: usize = 0;
            let (parts, used, lines) =
                self.ascii_records(body, line, |values, out: &mut Vec<[u32; 3]>| {
                    // the list's position among the values: every property before it is one
                    // value, or a list of its own
                    let mut at = start;
                    for p in &props[..list] {
                        at += match p {
                            Property::Scalar(..) => 1,
                            Property::List(..) => 1 + values[at] as usize,
                        };
                    }
                    let n = values[at] as usize;
                    let idx = &values[at + 1..at + 1 + n];
                    // a triangle without a Vec of its own (one per face cost a fifth of the read)
                    if n == 3 {
                        let t = index3([idx[0], idx[1], idx[2]])
                            .ok_or_else(|| format!("vertex index {idx:?} is not a valid index"))?;
                        out.push(t);
                        return Ok(());
                    }
                    out.extend(polygon(idx)?);
                    Ok(())
                })?;
            return Ok((join(parts), used, lines));
        }
        if let Some(t) = self.triangle_stride(body, list) {
            return Ok(t);
        }
        let mut out = Vec::with_capacity(self.element.count);
        let mut at = 0;
        for r in 0..self.element.count {
            let (_, lists, used) = self.binary_record(&body[at..], r)?;
            let k = props[..list]
                .iter()
                .filter(|p| matches!(p, Property::List(..)))
                .count();
            out.extend(polygon(&lists[k]).map_err(|m| self.error(r, None, &m))?);
            at += used;
        }
        Ok((out, at, 0))
    }

    /// Binary faces when the element is the index list alone and every face is a triangle
    /// (the scans' layout): a fixed stride, decoded in parallel. `None` when not.
    #[allow(clippy::type_complexity)]
    fn triangle_stride(&self, body: &[u8], list: usize) -> Option<(Vec<[u32; 3]>, usize, usize)> {
        let Property::List(_, c, t) = self.element.properties[list] else {
            return None;
        };
        if self.element.properties.len() != 1 {
            return None;
        }
        let stride = c.size() + 3 * t.size();
        let bytes = stride.checked_mul(self.element.count)?;
        let b = body.get(..bytes)?;
        let format = self.format;
        let all_three = b
            .par_chunks(stride * RANGE)
            .all(|r| r.chunks_exact(stride).all(|f| c.read(f, format) == 3.0));
        if !all_three {
            return None;
        }
        let tris: Option<Vec<[u32; 3]>> = b
            .par_chunks(stride * RANGE)
            .flat_map_iter(|r| {
                r.chunks_exact(stride).map(move |f| {
                    let v = |k: usize| t.read(&f[c.size() + k * t.size()..], format);
                    index3([v(0), v(1), v(2)])
                })
            })
            .collect();
        // a negative or oversized index: the record-by-record path names it
        Some((tris?, bytes, 0))
    }

    /// Skips an element that is not read (its bytes and lines).
    fn skip(&self, body: &[u8], line: usize) -> Result<(usize, usize), ObjError> {
        if self.format == Format::Ascii {
            let (_, used, lines) = self.ascii_records(body, line, |_, _: &mut ()| Ok(()))?;
            return Ok((used, lines));
        }
        if let Some(size) = self.element.fixed_size() {
            let bytes = size * self.element.count;
            if bytes > body.len() {
                return Err(self.error(body.len() / size.max(1), None, "the file ends inside it"));
            }
            return Ok((bytes, 0));
        }
        let mut at = 0;
        for r in 0..self.element.count {
            at += self.binary_record(&body[at..], r)?.2;
        }
        Ok((at, 0))
    }
}

/// The ranges' arrays as one, in order (copied in parallel).
fn join<T: Send + Sync + Copy>(parts: Vec<Vec<T>>) -> Vec<T> {
    let mut out = Vec::with_capacity(parts.iter().map(Vec::len).sum());
    out.par_extend(parts.par_iter().flat_map_iter(|p| p.iter().copied()));
    out
}

/// One ASCII word as a value of type `s`.
fn ascii_word(w: &str, s: Scalar) -> Result<f64, String> {
    let name = match s {
        Scalar::F32 => {
            return w
                .parse::<f32>()
                .map(f64::from)
                .map_err(|_| format!("`{w}` is not a number (float)"));
        }
        Scalar::F64 => {
            return w
                .parse::<f64>()
                .map_err(|_| format!("`{w}` is not a number (double)"));
        }
        Scalar::I8 => "char",
        Scalar::U8 => "uchar",
        Scalar::I16 => "short",
        Scalar::U16 => "ushort",
        Scalar::I32 => "int",
        Scalar::U32 => "uint",
    };
    let v = parse_i64(w).ok_or_else(|| format!("`{w}` is not a number ({name})"))?;
    let (lo, hi) = match s {
        Scalar::I8 => (i8::MIN as i64, i8::MAX as i64),
        Scalar::U8 => (0, u8::MAX as i64),
        Scalar::I16 => (i16::MIN as i64, i16::MAX as i64),
        Scalar::U16 => (0, u16::MAX as i64),
        Scalar::I32 => (i32::MIN as i64, i32::MAX as i64),
        _ => (0, u32::MAX as i64),
    };
    if v < lo || v > hi {
        return Err(format!("{v} is outside a {name}'s range"));
    }
    Ok(v as f64)
}

/// `w` as `i64::from_str` reads it: plain digits (the indices and counts of nearly every
/// file) read in place, any other word by `str::parse`, so every word gets `parse`'s value
/// or its refusal (`parse` was a sixth of an ASCII read).
fn parse_i64(w: &str) -> Option<i64> {
    let b = w.as_bytes();
    // 18 digits are below 2^63: no overflow to check
    if !b.is_empty() && b.len() <= 18 && b.iter().all(u8::is_ascii_digit) {
        return Some(b.iter().fold(0i64, |v, &d| v * 10 + i64::from(d - b'0')));
    }
    w.parse().ok()
}

/// Three vertex indices as u32, if each is a whole number in range.
fn index3(v: [f64; 3]) -> Option<[u32; 3]> {
    let ok = |x: f64| x >= 0.0 && x <= u32::MAX as f64 && x.fract() == 0.0;
    v.iter().all(|&x| ok(x)).then(|| v.map(|x| x as u32))
}

/// A polygon's indices fan-split into triangles `(v0, v_i, v_i+1)`, as the OBJ reader
/// splits them.
fn polygon(idx: &[f64]) -> Result<Vec<[u32; 3]>, String> {
    if idx.len() < 3 {
        return Err(format!("a face of {} vertices", idx.len()));
    }
    (1..idx.len() - 1)
        .map(|i| {
            index3([idx[0], idx[i], idx[i + 1]]).ok_or_else(|| {
                format!(
                    "vertex index {:?} is not a valid index",
                    [idx[0], idx[i], idx[i + 1]]
                )
            })
        })
        .collect()
}

/// The non-blank lines of `b` (a line with anything but ASCII white space) and its line
/// ends, in one pass.
fn count_lines(b: &[u8]) -> (usize, usize) {
    let (mut records, mut newlines, mut blank) = (0, 0, true);
    for &c in b {
        if c == b'\n' {
            newlines += 1;
            records += usize::from(!blank);
            blank = true;
        } else if !c.is_ascii_whitespace() {
            blank = false;
        }
    }
    (records + usize::from(!blank), newlines)
}

/// The byte just past the `n`-th non-blank line of `b` (its `\n` included) and the lines
/// up to there; `None` if `b` has fewer.
fn nth_record_end(b: &[u8], n: usize) -> Option<(usize, usize)> {
    if n == 0 {
        return Some((0, 0));
    }
    let (mut seen, mut lines, mut at) = (0, 0, 0);
    while at < b.len() {
        let end = b[at..]
            .iter()
            .position(|&c| c == b'\n')
            .map_or(b.len(), |i| at + i);
        lines += 1;
        if b[at..end].iter().any(|c| !c.is_ascii_whitespace()) {
            seen += 1;
            if seen == n {
                return Some(((end + 1).min(b.len()), lines));
            }
        }
        at = end + 1;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn integers_read_as_str_parse_reads_them() {
        for w in [
            "0",
            "7",
            "007",
            "123456789012345678",
            "999999999999999999",
            "9223372036854775807",
            "9223372036854775808",
            "00000000000000000000001",
            "-1",
            "+1",
            "-0",
            "-",
            "+",
            "",
            "+-1",
            "1.0",
            "1e3",
            "\u{661}",
        ] {
            assert_eq!(parse_i64(w), w.parse::<i64>().ok(), "{w:?}");
        }
    }

    proptest! {
        #[test]
        fn any_word_reads_as_str_parse_reads_it(w in "[-+0-9x.]{0,22}") {
            prop_assert_eq!(parse_i64(&w), w.parse::<i64>().ok());
        }

        /// The one-pass count against its definition: non-blank pieces between `\n`s, and
        /// the `\n`s.
        #[test]
        fn line_counts_are_the_pieces_with_something_in_them(b in proptest::collection::vec(
            prop_oneof![Just(b'\n'), Just(b' '), Just(b'\r'), Just(b'\t'), Just(0x0b), Just(b'1'), Just(0xa0)],
            0..64,
        )) {
            let records = b
                .split(|&c| c == b'\n')
                .filter(|l| l.iter().any(|c| !c.is_ascii_whitespace()))
                .count();
            let newlines = b.iter().filter(|&&c| c == b'\n').count();
            prop_assert_eq!(count_lines(&b), (records, newlines));
        }
    }
}

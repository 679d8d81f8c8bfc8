//! Image files whose headers claim more than they hold: each reader refuses them from the
//! header, before allocating for the claim (crafted PFM, Radiance HDR, PNG and EXR files).

use crate::common::refshade;

/// CRC-32 (ISO-HDLC, PNG's), bit by bit.
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ 0xEDB8_8320
            } else {
                c >> 1
            };
        }
    }
    !c
}

fn png_claiming(w: u32, h: u32) -> Vec<u8> {
    fn chunk(t: &[u8], d: &[u8]) -> Vec<u8> {
        let mut c = (d.len() as u32).to_be_bytes().to_vec();
        c.extend(t);
        c.extend(d);
        c.extend(crc32(&[t, d].concat()).to_be_bytes());
        c
    }
    let mut ihdr = w.to_be_bytes().to_vec();
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]);
    let mut f = b"\x89PNG\r\n\x1a\n".to_vec();
    f.extend(chunk(b"IHDR", &ihdr));
    f.extend(chunk(
        b"IDAT",
        &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01],
    ));
    f.extend(chunk(b"IEND", &[]));
    f
}

/// An EXR refshade wrote, its data window set to `(x0, y0)–(x1, y1)`.
fn exr_claiming(d: &std::path::Path, window: [i32; 4]) -> Vec<u8> {
    std::fs::write(
        d.join("s.toml"),
        "[render]\nwidth = 8\nheight = 6\n[[object]]\nshape = \"cube\"\n",
    )
    .unwrap();
    assert!(
        refshade(d, &["render", "s.toml", "--exr", "s.exr", "-o", "s.png"])
            .status
            .success()
    );
    let mut b = std::fs::read(d.join("s.exr")).unwrap();
    let name = b"dataWindow\0box2i\0";
    let at = b.windows(name.len()).position(|w| w == name).unwrap() + name.len() + 4;
    for (k, v) in window.iter().enumerate() {
        b[at + 4 * k..at + 4 * k + 4].copy_from_slice(&v.to_le_bytes());
    }
    b
}

#[test]
fn crc_is_pngs() {
    assert_eq!(crc32(b"IEND"), 0xAE42_6082);
}

#[test]
fn headers_that_claim_more_than_the_file_holds_are_refused_first() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let big = 1_000_000_000;
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "big.pfm",
            b"PF\n1000000000 1000000000\n-1.0\n0000".to_vec(),
            "1000000000x1000000000 needs 12000000000000000000 bytes of samples, the file holds 4",
        ),
        (
            "big.hdr",
            b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1000000000 +X 1000000000\n0000".to_vec(),
            "larger than refshade reads (512 MiB): its header claims 1000000000x1000000000",
        ),
        (
            "big.png",
            png_claiming(100_000, 100_000),
            "larger than refshade reads (512 MiB): its header claims 100000x100000",
        ),
        (
            "big.exr",
            exr_claiming(d, [0, 0, big, big]),
            "cannot read EXR",
        ),
        (
            // 8 columns, 10⁷ rows: 625,000 ZIP chunks, whose offsets the file does not hold
            "tall.exr",
            exr_claiming(d, [0, 0, 7, 9_999_999]),
            "in 625000 chunks, whose offset table alone needs 5000000 bytes",
        ),
        (
            // the `image` fuzz target's find (2026-12-23): a 410-byte file with a window of
            // 1.1·10⁹ pixels, one chunk declared, made the decoder ask for 4.4 GB
            "fuzz.exr",
            include_bytes!("data/fuzz/exr-window-claims-4gb.exr").to_vec(),
            "a 410-byte file holds at most 423120 with ZIP16 compression (at most 1032:1)",
        ),
        (
            "wrap.exr",
            exr_claiming(d, [i32::MIN, i32::MIN, i32::MAX, i32::MAX]),
            "window size exceeding integer maximum",
        ),
    ];
    for (name, bytes, needle) in &cases {
        std::fs::write(d.join(name), bytes).unwrap();
        let out = refshade(d, &["compare", name, "s.png"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.contains(name) && err.contains(needle),
            "{name}: {needle:?} not in {err}"
        );
    }
}

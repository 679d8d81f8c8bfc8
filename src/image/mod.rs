//! Images: linear float RGB buffers, tone mapping to 8 bits, and file output.

pub mod heatmap;
pub mod input;
pub mod io;
pub mod openexr;

pub use aov::{Aovs, FrameSlices, frame_buffers_beside, split_frame};

mod aov {
    use super::Image;

    /// Per-pixel buffers beside the beauty image, the same for every path (the reference and
    /// the rasterizer write the same files).
    #[derive(Clone, Debug)]
    pub struct Aovs {
        /// The emissive term (averaged over the pixel's samples).
        pub emissive: Image,
        /// The ambient term.
        pub ambient: Image,
        /// The diffuse term.
        pub diffuse: Image,
        /// The specular term.
        pub specular: Image,
        /// The background's share (background colour × fraction of samples that missed), so
        /// that `emissive + ambient + diffuse + specular + background` is the beauty image.
        pub background: Image,
        /// Scene-global triangle id under the pixel centre, `u32::MAX` where nothing was hit.
        pub triangle_id: Vec<u32>,
        /// Object index under the pixel centre, `u32::MAX` where nothing was hit.
        pub object_id: Vec<u32>,
        /// Distance from the eye to the surface under the pixel centre (`+∞` on background).
        pub depth: Vec<f32>,
        /// The oriented shading normal under the pixel centre, in the render's space (view
        /// space by default); 0 on background.
        pub normal: Image,
    }

    impl Aovs {
        /// Buffers for a `width × height` image, initialized to the background values (black,
        /// no id, infinite depth, zero normal).
        pub fn new(width: u32, height: u32) -> Self {
            Self::with_images(width, height, Image::new)
        }

        /// [`Aovs::new`] with every page written once (see [`Image::prefaulted`]).
        pub fn prefaulted(width: u32, height: u32) -> Self {
            Self::with_images(width, height, Image::prefaulted)
        }

        /// The buffers, the images made by `image` (the id and depth buffers are filled
        /// with non-zero values, so their pages are written in any case).
        fn with_images(width: u32, height: u32, image: fn(u32, u32) -> Image) -> Self {
            let n = width as usize * height as usize;
            Aovs {
                emissive: image(width, height),
                ambient: image(width, height),
                diffuse: image(width, height),
                specular: image(width, height),
                background: image(width, height),
                triangle_id: vec![u32::MAX; n],
                object_id: vec![u32::MAX; n],
                depth: vec![f32::INFINITY; n],
                normal: image(width, height),
            }
        }
    }

    /// Runs `prepare` on the calling thread while a thread of its own allocates the beauty
    /// image and (when `aovs`) the AOV buffers of a `width × height` frame and writes each
    /// of their pages once ([`Image::prefaulted`]), and returns both when both are done.
    /// The buffers are the same as [`Image::new`] and [`Aovs::new`] give; only when the
    /// kernel's first-write cost is paid changes: beside the preparation instead of in the
    /// first pass over the pixels.
    pub fn frame_buffers_beside<T: Send>(
        width: u32,
        height: u32,
        aovs: bool,
        prepare: impl FnOnce() -> T,
    ) -> (T, Image, Option<Aovs>) {
        std::thread::scope(|s| {
            let buffers = s.spawn(move || {
                (
                    Image::prefaulted(width, height),
                    aovs.then(|| Aovs::prefaulted(width, height)),
                )
            });
            let t = prepare();
            let (image, aovs) = buffers.join().expect("allocating the frame buffers");
            (t, image, aovs)
        })
    }

    /// A run of rows of the beauty image and of every AOV buffer (the AOV slices are empty
    /// when there are no AOVs). The runs are disjoint, so a parallel loop writes the final
    /// buffers in place.
    pub struct FrameSlices<'a> {
        /// Index of the run (its first row is `index · rows per run`).
        pub index: usize,
        /// Beauty pixels.
        pub beauty: &'a mut [[f32; 3]],
        /// Emissive, ambient, diffuse, specular, background.
        pub terms: [&'a mut [[f32; 3]]; 5],
        /// Shading normal.
        pub normal: &'a mut [[f32; 3]],
        /// Triangle ids.
        pub id: &'a mut [u32],
        /// Object ids.
        pub obj: &'a mut [u32],
        /// Depth.
        pub depth: &'a mut [f32],
    }

    /// Splits `image` and `aovs` into runs of `len` pixels (whole rows), in order.
    pub fn split_frame<'a>(
        image: &'a mut Image,
        aovs: Option<&'a mut Aovs>,
        len: usize,
    ) -> Vec<FrameSlices<'a>> {
        let beauty = image.pixels.chunks_mut(len).enumerate();
        match aovs {
            Some(a) => {
                let mut e = a.emissive.pixels.chunks_mut(len);
                let mut am = a.ambient.pixels.chunks_mut(len);
                let mut d = a.diffuse.pixels.chunks_mut(len);
                let mut sp = a.specular.pixels.chunks_mut(len);
                let mut bg = a.background.pixels.chunks_mut(len);
                let mut nr = a.normal.pixels.chunks_mut(len);
                let mut id = a.triangle_id.chunks_mut(len);
                let mut ob = a.object_id.chunks_mut(len);
                let mut de = a.depth.chunks_mut(len);
                beauty
                    .map(|(index, b)| FrameSlices {
                        index,
                        beauty: b,
                        terms: [
                            e.next().unwrap(),
                            am.next().unwrap(),
                            d.next().unwrap(),
                            sp.next().unwrap(),
                            bg.next().unwrap(),
                        ],
                        normal: nr.next().unwrap(),
                        id: id.next().unwrap(),
                        obj: ob.next().unwrap(),
                        depth: de.next().unwrap(),
                    })
                    .collect()
            }
            None => beauty
                .map(|(index, b)| FrameSlices {
                    index,
                    beauty: b,
                    terms: Default::default(),
                    normal: &mut [],
                    id: &mut [],
                    obj: &mut [],
                    depth: &mut [],
                })
                .collect(),
        }
    }
}

use crate::scene::Tone;

/// A linear RGB image, row-major, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width·height` pixels.
    pub pixels: Vec<[f32; 3]>,
}

impl Image {
    /// A black image.
    pub fn new(width: u32, height: u32) -> Self {
        Image {
            width,
            height,
            pixels: vec![[0.0; 3]; width as usize * height as usize],
        }
    }

    /// A black image whose every memory page has been written once. A zeroed allocation
    /// of this size is fresh memory from the OS, and the kernel zeroes each page on its
    /// first write — in a one-shot process on a virtual machine that was a third of the
    /// reference's `render_s` on a 1080p frame. [`frame_buffers_beside`] does it on a
    /// thread of its own while the scene is prepared.
    pub fn prefaulted(width: u32, height: u32) -> Self {
        let mut image = Image::new(width, height);
        let stride = 4096 / std::mem::size_of::<[f32; 3]>();
        for p in image.pixels.iter_mut().step_by(stride) {
            // a volatile store of the value already there: the compiler may not drop it
            // as a no-op, and the pixel stays black
            // SAFETY: `p` is a valid, aligned, exclusive reference.
            unsafe { std::ptr::write_volatile(p, [0.0; 3]) };
        }
        image
    }

    /// The pixel at column `x`, row `y`.
    pub fn get(&self, x: u32, y: u32) -> [f32; 3] {
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// The largest channel value (0 for an empty or all-black image; NaNs are ignored).
    pub fn max_channel(&self) -> f32 {
        self.pixels
            .iter()
            .flatten()
            .fold(0.0f32, |m, &v| if v > m { v } else { m })
    }

    /// Number of pixels with a NaN or infinite channel.
    pub fn non_finite_pixels(&self) -> u64 {
        self.pixels
            .iter()
            .filter(|p| !p.iter().all(|v| v.is_finite()))
            .count() as u64
    }

    /// Number of NaN or infinite channel values.
    pub fn non_finite_count(&self) -> usize {
        self.pixels
            .iter()
            .flatten()
            .filter(|v| !v.is_finite())
            .count()
    }

    /// The 8-bit image after tone mapping: `round(255·clamp(T(I), 0, 1))`, no gamma, with
    /// `T(I) = I` (clamp), `I/max` (normalize; black stays black when `max = 0`), or
    /// `I·exposure` (exposure).
    pub fn to_8bit(&self, tone: Tone) -> Vec<[u8; 3]> {
        let scale = self.tone_scale(tone);
        self.pixels
            .iter()
            .map(|p| p.map(|v| to_byte(v * scale)))
            .collect()
    }

    /// The factor `s` of [`Image::to_8bit`]'s tone map `T(I) = s·I`: 1 (clamp), `1/max`
    /// (normalize: 1 when `max = 0`, 0 when it is infinite), or the exposure.
    pub fn tone_scale(&self, tone: Tone) -> f32 {
        match tone {
            Tone::Clamp => 1.0,
            Tone::Normalize => {
                let m = self.max_channel();
                if m > 0.0 && m.is_finite() {
                    1.0 / m
                } else if m > 0.0 {
                    0.0
                } else {
                    1.0
                }
            }
            Tone::Exposure { exposure } => exposure as f32,
        }
    }

    /// A checksum of the float data (SHA-256 of the little-endian bytes, hex): equal
    /// checksums mean bit-identical images.
    pub fn checksum(&self) -> String {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        h.update(self.width.to_le_bytes());
        h.update(self.height.to_le_bytes());
        if cfg!(target_endian = "little") {
            // the values' little-endian bytes are their bytes in memory: one update of the
            // whole buffer (an update per 4-byte value took three times as long at 1080p)
            h.update(bytemuck::cast_slice::<[f32; 3], u8>(&self.pixels));
        } else {
            for p in &self.pixels {
                for v in p {
                    h.update(v.to_le_bytes());
                }
            }
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }
}

/// `round(255·clamp(v, 0, 1))` (NaN → 0; halves round away from zero, as `f32::round`).
#[inline]
pub fn to_byte(v: f32) -> u8 {
    let c = if v > 0.0 { v.min(1.0) } else { 0.0 };
    (c * 255.0).round() as u8
}

#[cfg(test)]
mod tests {

    #[test]
    fn the_checksum_is_sha256_of_the_little_endian_values() {
        use sha2::{Digest, Sha256};
        let mut img = Image::new(3, 2);
        let odd = [
            0.0,
            -0.0,
            f32::NAN,
            f32::MIN_POSITIVE / 2.0,
            -1.5,
            f32::INFINITY,
        ];
        for (i, p) in img.pixels.iter_mut().enumerate() {
            *p = [odd[i], odd[(i + 1) % 6] * 3.0, i as f32 / 7.0];
        }
        // the definition, value by value
        let mut h = Sha256::new();
        h.update(3u32.to_le_bytes());
        h.update(2u32.to_le_bytes());
        for p in &img.pixels {
            for v in p {
                h.update(v.to_le_bytes());
            }
        }
        let want: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(img.checksum(), want);
    }

    use super::*;

    #[test]
    fn prefaulted_buffers_are_the_ordinary_ones() {
        // an odd size, so the last page is partly used
        let (w, h) = (997, 13);
        let image = Image::prefaulted(w, h);
        assert_eq!(image.pixels, Image::new(w, h).pixels);
        let (value, beauty, aovs) = frame_buffers_beside(w, h, true, || 42);
        assert_eq!(value, 42);
        assert_eq!(beauty.pixels, image.pixels);
        let (a, b) = (aovs.unwrap(), Aovs::new(w, h));
        for (x, y) in [
            (&a.emissive, &b.emissive),
            (&a.specular, &b.specular),
            (&a.normal, &b.normal),
        ] {
            assert_eq!(x.pixels, y.pixels);
        }
        assert_eq!(a.triangle_id, b.triangle_id);
        assert_eq!(a.depth, b.depth);
        assert!(frame_buffers_beside(w, h, false, || ()).2.is_none());
    }

    #[test]
    fn tone_mapping() {
        let mut im = Image::new(2, 1);
        im.pixels = vec![[0.5, 2.0, -1.0], [0.25, f32::NAN, 1.0]];
        assert_eq!(im.to_8bit(Tone::Clamp), vec![[128, 255, 0], [64, 0, 255]]);
        assert_eq!(im.to_8bit(Tone::Normalize)[0], [64, 255, 0]);
        assert_eq!(
            im.to_8bit(Tone::Exposure { exposure: 0.5 })[1],
            [32, 0, 128]
        );
        let black = Image::new(3, 3);
        assert!(
            black
                .to_8bit(Tone::Normalize)
                .iter()
                .all(|p| *p == [0, 0, 0])
        );
    }
}

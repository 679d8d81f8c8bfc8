//! The allocator, shared by the binary, the benchmarks and the Python module: mimalloc,
//! except that the largest blocks are mapped from the kernel directly, so that a vector
//! growing by doubling moves its pages instead of copying them (`mremap`).
//!
//! Why: a one-shot render spends most of its time in the kernel zeroing pages it writes for
//! the first time (`perf`: 47–82% of the samples in `clear_page_erms` on this kind of VM,
//! docs/benchmarks.md, "Stop 24"). A vector that grows to S bytes by doubling through an
//! allocator that copies writes about 2S bytes of fresh memory — every old buffer is copied
//! into a new one twice its size; moving the pages writes S. The OBJ loader's vectors, the
//! BVH builder's and every `collect` of unknown length grow that way. A block mapped
//! directly is also zero without a `memset` (`alloc_zeroed`). When freed, up to four such
//! blocks (256 MiB in all) keep their pages for the next large blocks, which then fault
//! nothing; the rest go back to the kernel.
//!
//! The mapped path needs `mremap`, which only Linux has: on every other system (macOS,
//! Windows, the BSDs) [`sys::MAPS`] is false and every block is mimalloc's.

use std::alloc::{GlobalAlloc, Layout};
use std::ffi::c_void;

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use sys::{MAPS, map_pages, remap_pages, unmap_pages};

use mimalloc::MiMalloc;

/// Blocks of at least this many bytes are mapped directly. Large enough that the system
/// call and the page faults on 4 KiB pages are nothing next to writing the block (16 MiB is
/// 4096 pages; the block's first writes cost milliseconds), small enough to catch a frame's
/// buffers and a large mesh's arrays.
const MAPPED: usize = 16 << 20;

/// The page size the mapped path assumes for alignment; larger alignments go to mimalloc.
const PAGE: usize = 4096;

/// Whether new large blocks are mapped (false once [`keep_freed_memory`] asks mimalloc to
/// keep everything it frees for reuse).
static MAP_LARGE: AtomicBool = AtomicBool::new(true);

/// mimalloc, with blocks of [`MAPPED`] bytes or more mapped from the kernel (`mmap`,
/// grown and shrunk with `mremap`; on free kept for reuse or unmapped). Which of the two owns a block is
/// asked of mimalloc (`mi_is_in_heap_region`), so a block is freed by whoever made it
/// whatever [`keep_freed_memory`] was when it was made.
pub struct Allocator;

fn mapped_size(size: usize) -> usize {
    size.div_ceil(PAGE) * PAGE
}

/// Whether a block of this layout, made now, would be mapped.
fn wants_map(size: usize, align: usize) -> bool {
    MAPS && size >= MAPPED && align <= PAGE && MAP_LARGE.load(Ordering::Relaxed)
}

/// Whether the block at `ptr` of `size` bytes was mapped (mimalloc knows its own blocks).
fn is_mapped(ptr: *mut u8, size: usize) -> bool {
    // SAFETY: a lookup in mimalloc's page map, valid for any address
    MAPS && size >= MAPPED
        && !unsafe { libmimalloc_sys::mi_is_in_heap_region(ptr as *const c_void) }
}

/// Freed mapped blocks kept with their pages for the next large block.
///
/// Why: the kernel zeroes every page a process touches for the first time, and on this kind
/// of VM that costs 0.1–8 GB/s (docs/benchmarks.md, "Stop 24"). A one-shot run frees large
/// blocks and soon makes others of like size (obvhs's build arrays, then the wide tree and
/// the leaf blocks): a freed block handed on keeps its pages, and the next block's first
/// writes fault nothing.
static SPARE: Mutex<Spares> = Mutex::new(Spares([(0, 0); SPARES]));

/// How many freed blocks are kept.
const SPARES: usize = 4;

/// At most this many bytes are kept: what kept blocks may add to the peak before they are
/// reused or the process ends (measured: docs/benchmarks.md, "Stop 28").
const SPARE_BYTES: usize = 256 << 20;

/// The kept blocks as (address, mapped length), `(0, 0)` for an empty slot; bookkeeping
/// only (the caller maps and unmaps).
struct Spares([(usize, usize); SPARES]);

impl Spares {
    /// A kept block for `len` mapped bytes, taken out of the list: the smallest of at least
    /// `len` (least to unmap), else the largest (most pages kept).
    fn take(&mut self, len: usize) -> Option<(usize, usize)> {
        let kept = |i: &usize| self.0[*i].1 > 0;
        let fits = (0..SPARES)
            .filter(|&i| self.0[i].1 >= len)
            .min_by_key(|&i| self.0[i].1);
        let i = fits.or_else(|| (0..SPARES).filter(kept).max_by_key(|&i| self.0[i].1))?;
        Some(std::mem::take(&mut self.0[i]))
    }

    /// Keeps the freed block `(ptr, len)`; returns the blocks to unmap: it, if larger than
    /// [`SPARE_BYTES`] or smaller than every kept one in a full list, else the kept ones it
    /// displaces (the smallest first) to stay within the bound.
    fn keep(&mut self, block: (usize, usize)) -> [(usize, usize); SPARES + 1] {
        let mut out = [(0, 0); SPARES + 1];
        if block.1 > SPARE_BYTES {
            out[0] = block;
            return out;
        }
        let smallest = (0..SPARES).min_by_key(|&i| self.0[i].1).expect("slots");
        out[0] = if self.0[smallest].1 < block.1 {
            std::mem::replace(&mut self.0[smallest], block)
        } else {
            block
        };
        let mut n = 1;
        while self.0.iter().map(|s| s.1).sum::<usize>() > SPARE_BYTES {
            let j = (0..SPARES)
                .filter(|&j| self.0[j].1 > 0)
                .min_by_key(|&j| self.0[j].1)
                .expect("a kept block");
            out[n] = std::mem::take(&mut self.0[j]);
            n += 1;
        }
        out
    }

    /// Every kept block, the list emptied.
    fn drain(&mut self) -> [(usize, usize); SPARES] {
        std::mem::replace(&mut self.0, [(0, 0); SPARES])
    }
}

fn unmap_all(blocks: &[(usize, usize)]) {
    for &(p, l) in blocks {
        if l > 0 {
            // SAFETY: a freed or kept mapping of this length that nothing uses
            unsafe { unmap_pages(p as *mut u8, l) };
        }
    }
}

fn spares() -> std::sync::MutexGuard<'static, Spares> {
    // the bookkeeping cannot panic half-way, so a poisoned lock still holds a valid list
    SPARE.lock().unwrap_or_else(|e| e.into_inner())
}

/// Keeps the freed mapping `(ptr, len)` for reuse (or unmaps it, or what it displaces).
fn keep_spare(ptr: *mut u8, len: usize) {
    let out = spares().keep((ptr as usize, len));
    unmap_all(&out);
}

/// Unmaps every kept block.
fn drop_spares() {
    let kept = spares().drain();
    unmap_all(&kept);
}

/// `size` bytes from a kept block (shrunk or grown to fit; its first `min(kept, size)` bytes
/// zeroed if `zeroed`, the grown tail being fresh pages), or freshly mapped.
fn map_or_reuse(size: usize, zeroed: bool) -> *mut u8 {
    let len = mapped_size(size);
    let Some((p, kept)) = spares().take(len) else {
        return map(size);
    };
    // SAFETY: `p` is a mapping of `kept` bytes nothing uses; shrinking is done in place,
    // growing may move it
    let q = unsafe { remap_pages(p as *mut u8, kept, len, kept < len) };
    if q.is_null() {
        // SAFETY: the mapping is still the one kept
        unsafe { unmap_pages(p as *mut u8, kept) };
        return map(size);
    }
    if zeroed {
        // SAFETY: the first `min(kept, len)` bytes are the kept pages, now ours
        unsafe { std::ptr::write_bytes(q as *mut u8, 0, kept.min(len)) };
    }
    q as *mut u8
}

/// Maps `size` bytes, with no advice on page size: the kernel's transparent huge page
/// policy stands. Asking for huge pages (`MADV_HUGEPAGE`) was measured and dropped: on this
/// kind of VM a 2 MiB page the host has not backed costs milliseconds to fault in, and
/// touching 1 GiB took 0.15–7.0 s with huge pages against 0.39–0.50 s with 4 KiB pages (a
/// C loop, alternated); the 1.3M-triangle OBJ loaded in 0.89–3.7 s against 0.76–0.93 s.
fn map(size: usize) -> *mut u8 {
    map_pages(mapped_size(size))
}

/// The system calls of the mapped path, where they exist.
#[cfg(target_os = "linux")]
mod sys {
    use std::ffi::c_void;

    /// Whether large blocks can be mapped and moved (Linux: `mmap`, `mremap`, `munmap`).
    pub const MAPS: bool = true;

    /// `len` bytes (a multiple of the page) of fresh zero pages, or null.
    pub fn map_pages(len: usize) -> *mut u8 {
        // SAFETY: an anonymous private mapping; no existing memory is touched
        let p = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
                -1,
                0,
            )
        };
        if p == libc::MAP_FAILED {
            std::ptr::null_mut()
        } else {
            p as *mut u8
        }
    }

    /// Resizes the mapping `(p, old)` to `new` bytes, moving it if `may_move`; null if
    /// the kernel refuses (the old mapping then stands).
    ///
    /// # Safety
    /// `(p, old)` is a mapping made by [`map_pages`] (or moved by this) that nothing else
    /// uses.
    pub unsafe fn remap_pages(p: *mut u8, old: usize, new: usize, may_move: bool) -> *mut u8 {
        let flags = if may_move { libc::MREMAP_MAYMOVE } else { 0 };
        // SAFETY: the caller's contract
        let q = unsafe { libc::mremap(p as *mut c_void, old, new, flags) };
        if q == libc::MAP_FAILED {
            std::ptr::null_mut()
        } else {
            q as *mut u8
        }
    }

    /// Returns the mapping `(p, len)` to the kernel.
    ///
    /// # Safety
    /// As for [`remap_pages`].
    pub unsafe fn unmap_pages(p: *mut u8, len: usize) {
        // SAFETY: the caller's contract
        unsafe { libc::munmap(p as *mut c_void, len) };
    }
}

/// Elsewhere nothing is mapped ([`MAPS`] is false, so no block takes the mapped path).
#[cfg(not(target_os = "linux"))]
mod sys {
    /// Whether large blocks can be mapped and moved: not without `mremap`.
    pub const MAPS: bool = false;

    /// Never called (no block is mapped): null, which the caller reports as out of memory.
    pub fn map_pages(_len: usize) -> *mut u8 {
        std::ptr::null_mut()
    }

    /// Never called (no block is mapped).
    ///
    /// # Safety
    /// None needed: it does nothing.
    pub unsafe fn remap_pages(_p: *mut u8, _old: usize, _new: usize, _may_move: bool) -> *mut u8 {
        std::ptr::null_mut()
    }

    /// Never called (no block is mapped).
    ///
    /// # Safety
    /// None needed: it does nothing.
    pub unsafe fn unmap_pages(_p: *mut u8, _len: usize) {}
}

/// mimalloc v3's `mi_option_allow_thp` (its position in `mi_option_e`, mimalloc.h).
const MI_OPTION_ALLOW_THP: libmimalloc_sys::mi_option_t = 43;

/// Whether mimalloc has been told to leave the page size to the kernel.
static THP_SETTLED: AtomicBool = AtomicBool::new(false);

/// Before the first block: mimalloc advises huge pages on the arenas it maps
/// (`MADV_HUGEPAGE`, its `allow_thp` option, on by default), which is the advice [`map`]
/// does not give, for the reason given there. Measured on the 1.3M-triangle OBJ, alternated,
/// four runs each: load 1.26–2.0 s and BVH build 0.80–1.05 s with mimalloc's advice, 0.83–0.86
/// and 0.53–0.62 s without; render and peak unchanged within noise. It must be set before
/// mimalloc maps its first arena (that mapping is advised once, when made), hence here.
#[inline(always)]
fn settle_page_advice() {
    if !THP_SETTLED.load(Ordering::Relaxed) {
        // SAFETY: setting an option is a plain store mimalloc allows at any time, from any
        // thread; two threads racing here store the same value
        unsafe { libmimalloc_sys::mi_option_set(MI_OPTION_ALLOW_THP, 0) };
        THP_SETTLED.store(true, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Allocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        settle_page_advice();
        if wants_map(layout.size(), layout.align()) {
            map_or_reuse(layout.size(), false)
        } else {
            // SAFETY: the caller's contract, passed on
            unsafe { MiMalloc.alloc(layout) }
        }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        settle_page_advice();
        if wants_map(layout.size(), layout.align()) {
            // a fresh mapping reads as zeros: no pass over the block (a kept one is cleared)
            map_or_reuse(layout.size(), true)
        } else {
            // SAFETY: the caller's contract, passed on
            unsafe { MiMalloc.alloc_zeroed(layout) }
        }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if is_mapped(ptr, layout.size()) {
            // `ptr` is a mapping of this length made by `map` (or moved by `mremap`)
            keep_spare(ptr, mapped_size(layout.size()));
        } else {
            // SAFETY: the caller's contract, passed on
            unsafe { MiMalloc.dealloc(ptr, layout) }
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let old_mapped = is_mapped(ptr, layout.size());
        let new_mapped = wants_map(new_size, layout.align()) || (old_mapped && new_size >= MAPPED);
        match (old_mapped, new_mapped) {
            (true, true) => {
                // SAFETY: `ptr` is a mapping of the old length; the kernel moves its pages
                unsafe { remap_pages(ptr, mapped_size(layout.size()), mapped_size(new_size), true) }
            }
            // SAFETY: the caller's contract, passed on
            (false, false) => unsafe { MiMalloc.realloc(ptr, layout, new_size) },
            _ => {
                // SAFETY: the new layout has the old alignment and a non-zero size (the
                // caller's contract); the copy is of the bytes both blocks have
                unsafe {
                    let new_layout = Layout::from_size_align_unchecked(new_size, layout.align());
                    let p = self.alloc(new_layout);
                    if !p.is_null() {
                        std::ptr::copy_nonoverlapping(ptr, p, layout.size().min(new_size));
                        self.dealloc(ptr, layout);
                    }
                    p
                }
            }
        }
    }
}

/// mimalloc v3's `mi_option_purge_delay` (its position in `mi_option_e`, mimalloc.h;
/// libmimalloc-sys names no constant for it).
const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// Tells mimalloc never to return freed memory to the OS (`purge_delay = −1`).
///
/// Why: a comparison allocates and frees some thirty frame-sized buffers, and a report or a
/// sweep runs many comparisons. With the default delay mimalloc hands them back, and every
/// reuse faults the pages in again: the kernel zeroing pages (2 MiB huge pages then) was ~15% of a 1080p
/// comparison (73,575 page faults in one `cargo bench --bench metrics` check, 650 with
/// this). The price is that the process keeps its peak memory until it exits, and freed
/// blocks not reused add to the peak; so only the commands that compare set it
/// (`cli::Command::reuses_frame_buffers`).
///
/// Large blocks made after the call come from mimalloc too (mapped blocks would go back to
/// the kernel when freed).
pub fn keep_freed_memory() {
    MAP_LARGE.store(false, Ordering::Relaxed);
    drop_spares();
    // SAFETY: setting an option is a plain store mimalloc allows at any time, from any
    // thread; an allocator other than mimalloc is not affected.
    unsafe { libmimalloc_sys::mi_option_set(MI_OPTION_PURGE_DELAY, -1) }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// `keep_freed_memory` changes where new large blocks come from, for the whole process:
    /// the tests that look at it run one at a time.
    static SERIAL: Mutex<()> = Mutex::new(());

    /// Fills `len` bytes at `p` with a pattern that depends on the position and `seed`.
    fn fill(p: *mut u8, len: usize, seed: u8) {
        for i in (0..len).step_by(4093) {
            unsafe { *p.add(i) = (i as u8).wrapping_mul(31).wrapping_add(seed) };
        }
        unsafe { *p.add(len - 1) = seed };
    }

    fn holds(p: *mut u8, len: usize, seed: u8) -> bool {
        (0..len)
            .step_by(4093)
            .all(|i| unsafe { *p.add(i) } == (i as u8).wrapping_mul(31).wrapping_add(seed))
    }

    #[test]
    fn blocks_keep_their_bytes_across_every_kind_of_realloc() {
        // small → large (mimalloc → mapped), large → larger (mremap), larger → smaller but
        // still large (mremap), large → small (mapped → mimalloc): the first bytes survive
        // each move, and the last block is freed by whoever made it
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let a = Allocator;
        let small = 1 << 20;
        let large = MAPPED + 12345;
        let larger = 3 * MAPPED + 7;
        unsafe {
            let layout = Layout::from_size_align(small, 8).unwrap();
            let p = a.alloc(layout);
            assert!(!p.is_null() && !is_mapped(p, small));
            fill(p, small, 1);
            let p = a.realloc(p, layout, large);
            assert!(is_mapped(p, large), "a large block is mapped");
            assert!(holds(p, small, 1));
            fill(p, large, 2);
            let layout = Layout::from_size_align(large, 8).unwrap();
            let p = a.realloc(p, layout, larger);
            assert!(is_mapped(p, larger) && holds(p, large - 1, 2));
            fill(p, larger, 3);
            let layout = Layout::from_size_align(larger, 8).unwrap();
            let p = a.realloc(p, layout, large);
            assert!(is_mapped(p, large) && holds(p, large - 1, 3));
            let layout = Layout::from_size_align(large, 8).unwrap();
            let p = a.realloc(p, layout, small);
            assert!(!is_mapped(p, small) && holds(p, small - 1, 3));
            a.dealloc(p, Layout::from_size_align(small, 8).unwrap());
        }
    }

    #[test]
    fn the_kept_blocks_fit_best_and_stay_within_the_bound() {
        // bookkeeping only (made-up addresses): best fit, else the largest; a full list
        // displaces its smallest; the total never exceeds the bound
        let mib = 1 << 20;
        let mut s = Spares([(0, 0); SPARES]);
        assert_eq!(s.take(mib), None, "nothing kept");
        let none = [(0, 0); SPARES + 1];
        for (i, len) in [40, 20, 60, 30].into_iter().enumerate() {
            assert_eq!(s.keep((0x1000 * (i + 1), len * mib)), none);
        }
        assert_eq!(
            s.take(25 * mib),
            Some((0x4000, 30 * mib)),
            "the smallest that fits"
        );
        assert_eq!(
            s.take(100 * mib),
            Some((0x3000, 60 * mib)),
            "none fits: the largest"
        );
        // full again, then a smaller block than every kept one is handed back to unmap
        assert_eq!(s.keep((0x5000, 50 * mib)), none);
        assert_eq!(s.keep((0x6000, 45 * mib)), none);
        assert_eq!(s.keep((0x7000, 10 * mib))[0], (0x7000, 10 * mib));
        // a larger one displaces the smallest (20), and the bound displaces more
        let out = s.keep((0x8000, 200 * mib));
        assert_eq!(out[0], (0x2000, 20 * mib));
        let kept: usize = s.0.iter().map(|b| b.1).sum();
        assert!(kept <= SPARE_BYTES, "{kept}");
        assert_eq!(&out[1..3], &[(0x1000, 40 * mib), (0x6000, 45 * mib)]);
        // over the bound on its own: never kept
        let huge = (0x9000, SPARE_BYTES + PAGE);
        assert_eq!(s.keep(huge)[0], huge);
        let mut left: Vec<_> = s.drain().into_iter().filter(|b| b.1 > 0).collect();
        left.sort_unstable();
        assert_eq!(left, vec![(0x5000, 50 * mib), (0x8000, 200 * mib)]);
    }

    #[test]
    fn a_large_block_made_from_a_freed_one_reads_as_zeros_when_zeroed() {
        // whichever block it gets (other tests free large blocks too), a zeroed block is
        // zero and a plain one holds what is written to it, smaller or larger than the freed
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let a = Allocator;
        for (first, second) in [(3 * MAPPED, MAPPED + 5), (MAPPED + 5, 3 * MAPPED)] {
            unsafe {
                let l1 = Layout::from_size_align(first, 8).unwrap();
                let p = a.alloc(l1);
                std::ptr::write_bytes(p, 0xab, first);
                a.dealloc(p, l1);
                let l2 = Layout::from_size_align(second, 8).unwrap();
                let q = a.alloc_zeroed(l2);
                assert!(is_mapped(q, second));
                assert!((0..second).step_by(509).all(|i| *q.add(i) == 0));
                assert_eq!(*q.add(second - 1), 0);
                fill(q, second, 9);
                assert!(holds(q, second, 9));
                a.dealloc(q, l2);
            }
        }
    }

    #[test]
    fn a_zeroed_large_block_reads_as_zeros_and_odd_alignments_go_to_mimalloc() {
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let a = Allocator;
        unsafe {
            let layout = Layout::from_size_align(MAPPED + 1, 64).unwrap();
            let p = a.alloc_zeroed(layout);
            assert!(is_mapped(p, layout.size()) && p as usize % 64 == 0);
            assert!((0..layout.size()).step_by(997).all(|i| *p.add(i) == 0));
            assert_eq!(*p.add(layout.size() - 1), 0);
            a.dealloc(p, layout);
            // page-crossing alignments are mimalloc's to honour
            let layout = Layout::from_size_align(MAPPED, 2 * PAGE).unwrap();
            let p = a.alloc(layout);
            assert!(!p.is_null() && !is_mapped(p, MAPPED) && p as usize % (2 * PAGE) == 0);
            a.dealloc(p, layout);
        }
    }

    #[test]
    fn the_option_number_is_allow_thp_and_the_first_block_turns_it_off() {
        // v3's defaults around it (options.c): page_cross_thread_max_reclaim (42) is 32,
        // arena_max_object_size (45) 2 GiB in KiB, and allow_thp (43) 1 on Linux unless an
        // earlier block turned it off
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let get = |o| unsafe { libmimalloc_sys::mi_option_get(o) };
        assert_eq!(
            get(MI_OPTION_ALLOW_THP - 1),
            32,
            "the option before allow_thp"
        );
        assert_eq!(
            get(MI_OPTION_ALLOW_THP + 2),
            2 << 20,
            "two options after allow_thp"
        );
        let before = get(MI_OPTION_ALLOW_THP);
        assert!(
            before == 1 || THP_SETTLED.load(Ordering::Relaxed),
            "allow_thp read {before}"
        );
        let a = Allocator;
        let layout = Layout::from_size_align(64, 8).unwrap();
        unsafe { a.dealloc(a.alloc(layout), layout) };
        assert_eq!(get(MI_OPTION_ALLOW_THP), 0);
    }

    #[test]
    fn the_option_number_is_the_purge_delay() {
        // v3's default purge delay is 1000 ms; reading option 15 gives it, and after the call
        // it reads −1 (a wrong position would read some other option's value)
        let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
        let before = unsafe { libmimalloc_sys::mi_option_get(super::MI_OPTION_PURGE_DELAY) };
        super::keep_freed_memory();
        let after = unsafe { libmimalloc_sys::mi_option_get(super::MI_OPTION_PURGE_DELAY) };
        assert!(before == 1000 || before == -1, "option 15 read {before}");
        assert_eq!(after, -1);
        // and a large block made now is mimalloc's, kept when freed
        let a = Allocator;
        let layout = Layout::from_size_align(MAPPED, 8).unwrap();
        unsafe {
            let p = a.alloc(layout);
            assert!(!is_mapped(p, MAPPED));
            a.dealloc(p, layout);
        }
        MAP_LARGE.store(true, Ordering::Relaxed);
    }
}

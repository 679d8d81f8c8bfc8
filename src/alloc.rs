//! The allocator's settings, shared by the binary and the benchmarks (both make mimalloc
//! their global allocator).

/// mimalloc v3's `mi_option_purge_delay` (its position in `mi_option_e`, mimalloc.h;
/// libmimalloc-sys names no constant for it).
const MI_OPTION_PURGE_DELAY: libmimalloc_sys::mi_option_t = 15;

/// Tells mimalloc never to return freed memory to the OS (`purge_delay = −1`).
///
/// Why: a comparison allocates and frees some thirty frame-sized buffers, and a report or a
/// sweep runs many comparisons. With the default delay mimalloc hands them back, and every
/// reuse faults the pages in again: the kernel zeroing 2 MiB huge pages was ~15% of a 1080p
/// comparison (73,575 page faults in one `cargo bench --bench metrics` check, 650 with
/// this). The price is that the process keeps its peak memory until it exits, and freed
/// blocks not reused add to the peak; so only the commands that compare set it
/// (`cli::Command::reuses_frame_buffers`).
pub fn keep_freed_memory() {
    // SAFETY: setting an option is a plain store mimalloc allows at any time, from any
    // thread; an allocator other than mimalloc is not affected.
    unsafe { libmimalloc_sys::mi_option_set(MI_OPTION_PURGE_DELAY, -1) }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_option_number_is_the_purge_delay() {
        // v3's default purge delay is 1000 ms; reading option 15 gives it, and after the call
        // it reads −1 (a wrong position would read some other option's value)
        let before = unsafe { libmimalloc_sys::mi_option_get(super::MI_OPTION_PURGE_DELAY) };
        super::keep_freed_memory();
        let after = unsafe { libmimalloc_sys::mi_option_get(super::MI_OPTION_PURGE_DELAY) };
        assert!(before == 1000 || before == -1, "option 15 read {before}");
        assert_eq!(after, -1);
    }
}

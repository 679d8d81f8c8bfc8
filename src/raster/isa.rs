//! The band's two instruction sets, as types: the parameter of its two compiled copies
//! ([`crate::simd::fast_path`]). [`Portable`] is plain Rust, the baseline build's path;
//! [`Avx2`] is AVX2 intrinsics, used only in the copy compiled with AVX2 and taken where the
//! CPU has it. Each implements the band's vector steps — the box test
//! ([`super::boxes::BoxTest`]) and the resolve's runs ([`super::runs::RunLanes`]) — with the
//! same results, bit for bit.

/// Plain loops (and no box test): what every x86-64 CPU and every other architecture runs.
pub(super) struct Portable;

/// AVX2 intrinsics. Its methods may be called only from code compiled with AVX2 enabled
/// and run where the CPU has it (the band's AVX2 copy): there each intrinsic is inlined as
/// one instruction.
#[cfg(target_arch = "x86_64")]
pub(super) struct Avx2;

//! The parallel steps of [`super::build`]: each gives the bits of its sequential
//! counterpart in the parent module (the tests hold them to it), whatever the thread count.
//!
//! Only the weld is here: listing corners by vertex so the averaging and the vertex split
//! could run in parallel too was measured (5.2M triangles, 2 cores) to cost what it saved.

use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

use glam::DVec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap as HashMap;

use super::bits_key;

fn atomics(v: Vec<u32>) -> Vec<AtomicU32> {
    // collected in place: same size and alignment
    v.into_iter().map(AtomicU32::new).collect()
}

fn plain(v: Vec<AtomicU32>) -> Vec<u32> {
    v.into_iter().map(AtomicU32::into_inner).collect()
}

/// For each vertex, the first vertex at exactly the same position (−0 and +0 equal), as
/// [`super::weld`] finds it: the vertices are dealt into shards by a hash of their
/// position's bits (equal positions to the same shard), and each shard, small enough to
/// stay in cache, is welded on its own in index order.
pub(super) fn weld(positions: &[DVec3]) -> Vec<u32> {
    let key = |i: u32| bits_key(positions[i as usize]);
    // about 4096 vertices a shard; at most 2¹⁶ shards
    let bits = (positions.len() / 4096).max(1).ilog2().min(16);
    // murmur3's finalizer, unrelated to the Fx hash the shards' maps use: a shard's keys
    // must not share the map's bucket bits
    let shard = |k: [u64; 3]| {
        let mut h = k[0] ^ k[1].rotate_left(21) ^ k[2].rotate_left(42);
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^= h >> 33;
        h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
        h ^= h >> 33;
        (h >> (64 - bits)) as u32 & ((1u32 << bits) - 1)
    };
    let of: Vec<u32> = (0..positions.len() as u32)
        .into_par_iter()
        .map(|i| shard(key(i)))
        .collect();
    let mut shards: Vec<Vec<u32>> = vec![Vec::new(); 1 << bits];
    for (i, &s) in of.iter().enumerate() {
        shards[s as usize].push(i as u32);
    }
    drop(of);
    let topo = atomics(vec![0; positions.len()]);
    shards.par_iter().for_each(|members| {
        let hasher = rustc_hash::FxBuildHasher;
        let mut first: HashMap<[u64; 3], u32> =
            HashMap::with_capacity_and_hasher(members.len(), hasher);
        for &i in members {
            topo[i as usize].store(*first.entry(key(i)).or_insert(i), Relaxed);
        }
    });
    plain(topo)
}

// vote: appended to every stage's shader by `GpuContext::shader` (one copy of this file or its
// fallback). `subgroup_all(v)` is true only when v is true in every active invocation of the
// caller's subgroup (the SIMD group that runs together); false is always a correct answer, so a
// caller uses it only to skip work that no invocation of the group needs.
//
// Why: a branch on it is uniform, so a device skips the branch's code for the whole group when
// no invocation takes it. lavapipe (llvmpipe) runs the code of a divergent branch for every
// SIMD group with the lanes that skip it masked, and skips only a uniform branch not taken: a
// kernel's rare path (a warp's tap-by-tap border runs) otherwise costs every group its time.
// The vote has its own cost there: llvmpipe walks the lanes one by one in a loop, hundreds of
// instructions a vote, so it pays only in front of a larger block (a warp run's tap-by-tap path, a Canny
// row's sector test); in front of the Hough vote's list append, the blur's border reflection
// or the lane features' thinning it made the kernels slower.
// On a device without subgroups (wgpu's SUBGROUP feature) the driver uses the fallback, the
// same function with `subgroupAll(v)` replaced by `false`: the rare path then runs as before.
fn subgroup_all(v: bool) -> bool {
    return subgroupAll(v);
}

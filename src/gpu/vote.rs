//! The subgroup vote a stage shader may call (`subgroup_all` in shaders/vote.wgsl), appended to
//! every shader the context compiles: the subgroup version where the device has subgroups, else
//! its fallback, which answers `false` (always correct: callers only skip work with it).

/// shaders/vote.wgsl.
pub const SOURCE: &str = include_str!("../../shaders/vote.wgsl");

/// The vote in shaders/vote.wgsl, which the fallback replaces by `false`.
const SUBGROUP_VOTE: &str = "subgroupAll(v)";

/// The vote's WGSL: with subgroups (the device has wgpu's `SUBGROUP` feature) or the fallback.
pub fn source(subgroups: bool) -> String {
    if subgroups {
        SOURCE.to_string()
    } else {
        SOURCE.replace(SUBGROUP_VOTE, "false")
    }
}

/// A stage's shader with the vote appended.
pub fn with_vote(stage: &str, subgroups: bool) -> String {
    format!("{stage}\n{}", source(subgroups))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_fallback_replaces_the_vote() {
        assert!(super::SOURCE.contains(super::SUBGROUP_VOTE));
        let fallback = super::source(false);
        assert!(!fallback.contains("subgroupAll"));
        assert!(fallback.contains("return false;"));
    }
}

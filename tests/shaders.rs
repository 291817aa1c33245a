//! Every WGSL file of the crate parses and validates with naga (the compiler wgpu uses), as the
//! context compiles it: each stage's shader with the vote appended (shaders/vote.wgsl), the
//! fallback under the capabilities wgpu gives a plain compute device, the subgroup vote under
//! those of a device with subgroups; the 64-bit-integer variants under that capability, and
//! not without it.

use birdseye::gpu::vote;
use birdseye::stages::{SHADERS, SHADERS_INT64};
use wgpu::naga;

fn validate(name: &str, source: &str, capabilities: naga::valid::Capabilities) -> naga::Module {
    let module = naga::front::wgsl::parse_str(source)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), capabilities)
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
    module
}

#[test]
fn every_shader_parses_and_validates() {
    assert!(!SHADERS.is_empty());
    for (name, source) in SHADERS {
        let plain = validate(
            &format!("{name}.wgsl with the fallback vote"),
            &vote::with_vote(source, false),
            naga::valid::Capabilities::empty(),
        );
        validate(
            &format!("{name}.wgsl with the subgroup vote"),
            &vote::with_vote(source, true),
            naga::valid::Capabilities::SUBGROUP,
        );
        assert!(
            plain
                .entry_points
                .iter()
                .all(|ep| ep.stage == naga::ShaderStage::Compute),
            "{name}.wgsl has a non-compute entry point"
        );
    }
}

#[test]
fn the_int64_shaders_validate_with_64_bit_integers_only() {
    assert!(!SHADERS_INT64.is_empty());
    for (name, source) in SHADERS_INT64 {
        for vote in [false, true] {
            let source = vote::with_vote(source, vote);
            let caps = naga::valid::Capabilities::SHADER_INT64
                | if vote {
                    naga::valid::Capabilities::SUBGROUP
                } else {
                    naga::valid::Capabilities::empty()
                };
            validate(&format!("{name}.wgsl, vote {vote}"), &source, caps);
            let module = naga::front::wgsl::parse_str(&source).unwrap();
            let without = naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                caps - naga::valid::Capabilities::SHADER_INT64,
            )
            .validate(&module);
            assert!(
                without.is_err(),
                "{name}.wgsl validated without 64-bit integers"
            );
        }
    }
}

#[test]
fn the_subgroup_vote_needs_subgroups_and_its_fallback_does_not() {
    let module = naga::front::wgsl::parse_str(&vote::source(true)).unwrap();
    let plain = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::empty(),
    )
    .validate(&module);
    assert!(plain.is_err(), "subgroupAll validated without subgroups");
    validate(
        "vote.wgsl's fallback",
        &vote::source(false),
        naga::valid::Capabilities::empty(),
    );
}

#[test]
fn every_shader_file_is_registered() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "wgsl") {
            let stem = path.file_stem().unwrap().to_string_lossy().to_string();
            let text = std::fs::read_to_string(&path).unwrap();
            assert!(
                SHADERS
                    .iter()
                    .chain(SHADERS_INT64)
                    .any(|(_, s)| s.contains(&text))
                    || text == vote::SOURCE,
                "shaders/{stem}.wgsl is neither part of a shader in stages::SHADERS(_INT64) nor \
                 the vote"
            );
        }
    }
}

//! Every WGSL file of the crate parses and validates with naga (the compiler wgpu uses), with
//! the same capabilities wgpu gives a plain compute device.

use birdseye::stages::SHADERS;
use wgpu::naga;

#[test]
fn every_shader_parses_and_validates() {
    assert!(!SHADERS.is_empty());
    for (name, source) in SHADERS {
        let module = naga::front::wgsl::parse_str(source)
            .unwrap_or_else(|e| panic!("{name}.wgsl: {}", e.emit_to_string(source)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}.wgsl: {}", e.emit_to_string(source)));
        assert!(
            module
                .entry_points
                .iter()
                .all(|ep| ep.stage == naga::ShaderStage::Compute),
            "{name}.wgsl has a non-compute entry point"
        );
    }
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
                SHADERS.iter().any(|(_, s)| *s == text),
                "shaders/{stem}.wgsl is not in stages::SHADERS"
            );
        }
    }
}

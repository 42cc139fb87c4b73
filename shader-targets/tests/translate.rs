//! Portability without the hardware: both kernels — the paper arm's and the
//! n-link one's for every joint count 1…7 (shaders/chain/) — in every
//! specialization rled compiles (controller, ρ_L form, disturbance model,
//! friction, harmonic counts at their extremes) and both precisions, go
//! through naga's back ends as a driver stack would take them:
//!
//! - SPIR-V (Vulkan: NVIDIA, AMD, Intel, lavapipe): f32 and f64, each
//!   binary checked by Khronos' validator `spirv-val` (Debian's
//!   spirv-tools) for Vulkan 1.1 — where it is missing the check is
//!   skipped, visibly, unless `RLED_REQUIRE_SPIRV_VAL=1` (set by `.ci/run`);
//! - MSL (Metal, Apple): f32; the f64 kernel does not validate for a device
//!   without FLOAT64, which is what wgpu reports for every Metal device, so
//!   rled refuses `--precision f64` there before any translation;
//! - HLSL (DX12, shader model 6.0): f32 and f64.
//!
//! What cannot be checked without the platforms' own compilers (metal,
//! dxc) is that they accept the text; naga's writers and validator are the
//! same code wgpu runs on those platforms.

use naga::back::PipelineConstants;
use naga::valid::{Capabilities, ValidationFlags, Validator};
use rled::internals::kernel_source;
use rled::internals::Specialization;
use rled::internals::MAX_HARMONICS;
use rled::internals::{chain_kernel_source, ChainSpecialization, MAX_JOINTS};
use rled::Precision;

fn specializations() -> Vec<Specialization> {
    let mut out = Vec::new();
    for robust in [false, true] {
        for rho_l_poly in [false, true].into_iter().filter(|p| robust || !p) {
            for knows_disturbance in [false, true].into_iter().filter(|k| !robust || !k) {
                for n in [0, 1, MAX_HARMONICS as u32] {
                    out.push(Specialization {
                        robust,
                        rho_l_poly,
                        knows_disturbance,
                        // Both sides of the friction's specialization, across the harmonics.
                        has_coulomb: n == MAX_HARMONICS as u32,
                        rho_e_constant: robust && n == 1,
                        n_torque: n,
                        n_voltage: n,
                    });
                }
            }
        }
    }
    out
}

fn capabilities(precision: Precision) -> Capabilities {
    match precision {
        Precision::F64 => Capabilities::FLOAT64,
        Precision::F32 => Capabilities::empty(),
    }
}

/// The n-link kernel's specializations: every joint count, the robust law
/// (the one it runs), both ρ_L forms, friction and a constant ρ_E on and
/// off, harmonic counts at their extremes.
fn chain_specializations() -> Vec<ChainSpecialization> {
    let mut out = Vec::new();
    for joints in 1..=MAX_JOINTS {
        for rho_l_poly in [false, true] {
            for n in [0, 1, MAX_HARMONICS as u32] {
                out.push(ChainSpecialization {
                    joints,
                    rho_l_poly,
                    has_coulomb: n != 1,
                    rho_e_constant: n == 1,
                    n_torque: n,
                    n_voltage: MAX_HARMONICS as u32 - n,
                });
            }
        }
    }
    out
}

/// A kernel to translate: its WGSL and its pipeline constants.
struct Kernel {
    what: String,
    src: String,
    constants: PipelineConstants,
}

/// Every kernel rled compiles in `precision`.
fn kernels(precision: Precision) -> Vec<Kernel> {
    let constants = |c: &[(&str, f64)]| c.iter().map(|(k, v)| (k.to_string(), *v)).collect();
    let paper = specializations().into_iter().map(|spec| Kernel {
        what: format!("{precision:?} {spec:?}"),
        src: kernel_source(precision),
        constants: constants(&spec.constants()),
    });
    let chain = chain_specializations().into_iter().map(|spec| Kernel {
        what: format!("{precision:?} {spec:?}"),
        src: chain_kernel_source(spec.joints, precision),
        constants: constants(&spec.constants()),
    });
    paper.chain(chain).collect()
}

/// A kernel with its overrides applied, validated.
fn specialized(precision: Precision, kernel: &Kernel) -> (naga::Module, naga::valid::ModuleInfo) {
    let src = &kernel.src;
    let module = naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{}", e.emit_to_string(src)));
    let info = Validator::new(ValidationFlags::all(), capabilities(precision)).validate(&module).expect("the WGSL validates");
    let (module, info) =
        naga::back::pipeline_constants::process_overrides(&module, &info, Some((naga::ShaderStage::Compute, "main")), &kernel.constants)
            .unwrap_or_else(|e| panic!("{}: {e}", kernel.what));
    (module.into_owned(), info.into_owned())
}

#[test]
fn every_specialization_translates_to_spirv_and_reads_back() {
    for precision in [Precision::F32, Precision::F64] {
        for kernel in kernels(precision) {
            let (module, info) = specialized(precision, &kernel);
            let what = &kernel.what;
            let options = naga::back::spv::Options { lang_version: (1, 3), ..Default::default() };
            let pipeline = naga::back::spv::PipelineOptions { shader_stage: naga::ShaderStage::Compute, entry_point: "main".into() };
            let words = naga::back::spv::write_vec(&module, &info, &options, Some(&pipeline)).unwrap_or_else(|e| panic!("{what}: {e}"));
            assert_eq!(words[0], 0x0723_0203, "the SPIR-V magic number");
            let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
            // naga's own SPIR-V reader takes it back (its IR cannot hold
            // every SPIR-V form, so the module is not validated again).
            let back = naga::front::spv::parse_u8_slice(&bytes, &Default::default()).unwrap_or_else(|e| panic!("{what}: {e}"));
            assert!(back.entry_points.iter().any(|e| e.stage == naga::ShaderStage::Compute), "{what}");
            spirv_val(&bytes, what);
        }
    }
}

/// `spirv-val --target-env vulkan1.1` on a module, if the validator is here.
fn spirv_val(bytes: &[u8], what: &str) {
    let required = std::env::var("RLED_REQUIRE_SPIRV_VAL").is_ok_and(|v| v == "1");
    let dir = std::env::temp_dir().join(format!("rled-spirv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("kernel.spv");
    std::fs::write(&file, bytes).unwrap();
    match std::process::Command::new("spirv-val").arg("--target-env").arg("vulkan1.1").arg(&file).output() {
        Ok(o) => assert!(o.status.success(), "{what}: spirv-val rejects the SPIR-V: {}", String::from_utf8_lossy(&o.stderr)),
        Err(e) if required => panic!("RLED_REQUIRE_SPIRV_VAL=1 but spirv-val cannot run ({e}): apt-get install spirv-tools"),
        Err(e) => eprintln!("SKIPPED: spirv-val cannot run ({e}); install spirv-tools to validate the SPIR-V"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_f32_specialization_translates_to_msl_and_f64_is_refused() {
    let options = naga::back::msl::Options { lang_version: (2, 4), fake_missing_bindings: true, ..Default::default() };
    let pipeline =
        naga::back::msl::PipelineOptions { entry_point: Some((naga::ShaderStage::Compute, "main".into())), ..Default::default() };
    for kernel in kernels(Precision::F32) {
        let what = &kernel.what;
        let (module, info) = specialized(Precision::F32, &kernel);
        let (text, _) = naga::back::msl::write_string(&module, &info, &options, &pipeline).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert!(text.contains("kernel void main_"), "{what}: no compute entry point in the MSL");
        assert!(!text.contains("double"), "{what}: f64 in the f32 kernel");
    }
    // Metal has no f64: wgpu gives no Metal device FLOAT64, and the f64
    // kernel does not validate without it.
    for src in [kernel_source(Precision::F64), chain_kernel_source(6, Precision::F64)] {
        let module = naga::front::wgsl::parse_str(&src).unwrap();
        assert!(
            Validator::new(ValidationFlags::all(), Capabilities::empty()).validate(&module).is_err(),
            "an f64 kernel validated without FLOAT64"
        );
    }
}

#[test]
fn every_specialization_translates_to_hlsl() {
    let options =
        naga::back::hlsl::Options { shader_model: naga::back::hlsl::ShaderModel::V6_0, fake_missing_bindings: true, ..Default::default() };
    let pipeline = naga::back::hlsl::PipelineOptions { entry_point: Some((naga::ShaderStage::Compute, "main".into())) };
    for precision in [Precision::F32, Precision::F64] {
        for kernel in kernels(precision) {
            let what = &kernel.what;
            let (module, info) = specialized(precision, &kernel);
            let mut text = String::new();
            naga::back::hlsl::Writer::new(&mut text, &options, &pipeline)
                .write(&module, &info, None)
                .unwrap_or_else(|e| panic!("{what}: {e}"));
            assert!(text.contains("[numthreads(64, 1, 1)]"), "{what}: no compute entry point in the HLSL");
            assert_eq!(text.contains("double"), precision == Precision::F64, "{what}");
        }
    }
}

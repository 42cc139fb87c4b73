// config.wgsl — an arm's status, and the settings shared by every arm of a
// dispatch, for both kernels (the paper arm's engine.wgsl and the n-link
// chain/engine.wgsl); the n-link kernel leaves `model` unread.

const STATUS_RUNNING: u32 = 0u;
const STATUS_DIVERGED: u32 = 1u;

// Twin: gpu::layout::GpuConfigF32 / GpuConfigF64. Shared by every arm of a dispatch.
struct Config {
    n_arms: u32,
    step_begin: u32,
    step_count: u32,
    steps_total: u32,
    tail_start: u32,
    // The design of a design sweep the batch runs under (0 in a plain
    // sweep), written into every arm's state for the host to read back.
    design: u32,
    // t of the last anchor step of the disturbance clock at or before
    // step_begin (the f64 stage time, rounded): see `main`.
    anchor_time: real,
    dt: real,
    divergence_limit: real,
    alpha: real,
    k_l: real,
    k_e: real,
    inv_vs: real,
    inv_k_lower: real,
    eps_l: real,
    eps_e: real,
    // 1.0, read at run time: an optimization barrier for compensated_add.
    unit: real,
    // box: m_bar, c_bar, g_bar, f_bar, fs_bar, tl_bar; poly: z0, z1, z2
    rho_l: array<real, 6>,
    rho_e: array<real, 3>,
    // The corrective controller's model p̂ (model.md §1 order, one pad).
    model: array<real, 16>,
}


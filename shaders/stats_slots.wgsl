// stats_slots.wgsl — the per-arm statistics' slots, one S_<COLUMN> per row
// of the table in src/sim/stats.rs, in the table's order (checked by a test
// against STATISTICS), shared by the paper arm's kernel (stats.wgsl) and the
// n-link kernel (chain/stats.wgsl), which fold them.

const S_R_TAIL_MAX: u32 = 0u;
const S_E_TAIL_MAX: u32 = 1u;
const S_EDOT_TAIL_MAX: u32 = 2u;
const S_E_TAIL_RMS: u32 = 3u;
const S_UE_ABS_MAX: u32 = 4u;
const S_I_ABS_MAX: u32 = 5u;
const S_TAU_ABS_MAX: u32 = 6u;
const S_RATIO_L_MAX: u32 = 7u;
const S_RATIO_E_MAX: u32 = 8u;
const S_ENVELOPE_RATIO_MAX: u32 = 9u;
const S_V_TAIL_MAX: u32 = 10u;
// The hypothesis window's rows: t_hyp and hyp_fraction are formed by the
// host from the window's step counts (exactly, whatever the precision);
// the two maxima are the kernel's.
const S_T_HYP: u32 = 11u;
const S_HYP_FRACTION: u32 = 12u;
const S_LYAP_RATIO_MAX: u32 = 13u;
const S_ENVELOPE_HYP_RATIO_MAX: u32 = 14u;
const S_RATIO_L_TAIL_MAX: u32 = 15u;
const S_RATIO_E_TAIL_MAX: u32 = 16u;
// The drive's rows (model.md §13): the kernels run the ideal loop only, so
// far, and leave them at 0 (the host makes them NaN).
const S_V_SAT_FRACTION: u32 = 17u;
const S_I_SAT_FRACTION: u32 = 18u;
const S_UE_DRIVE_ERROR_MAX: u32 = 19u;
const S_RATIO_E_IDEAL_TAIL_MAX: u32 = 20u;
const STATS_LEN: u32 = 21u;

// What a running maximum of the window holds before its first value.
const EMPTY: real = -1.0;


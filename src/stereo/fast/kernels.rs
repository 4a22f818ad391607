//! The instruction sets (`Kernels`) and the one dispatch of every kernel to its AVX2 or portable
//! build, or to the register kernels of `registers.rs`.

use super::*;

/// The instruction sets the fast matcher's kernels are built for, chosen at run time
/// ([`Kernels::detected`]); all give the same disparities bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Kernels {
    /// Plain loops that LLVM vectorises for the target's baseline (SSE2 on x86-64).
    Portable,
    /// AVX2 and POPCNT (x86-64).
    Avx2,
    /// AVX2 with AVX-512 BITALG's byte popcount on 256-bit registers (x86-64 with AVX-512
    /// F, BW, VL and BITALG: Ice Lake, Sapphire Rapids, Zen 4 and later).
    Avx512Bitalg,
}

impl Kernels {
    /// The fastest set this CPU runs.
    pub fn detected() -> Kernels {
        [Kernels::Avx512Bitalg, Kernels::Avx2].into_iter().find(|k| k.is_available()).unwrap_or(Kernels::Portable)
    }

    /// Whether this CPU runs the set.
    pub fn is_available(self) -> bool {
        match self {
            Kernels::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Kernels::Avx2 => std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("popcnt"),
            #[cfg(target_arch = "x86_64")]
            Kernels::Avx512Bitalg => {
                Kernels::Avx2.is_available()
                    && std::is_x86_feature_detected!("avx512f")
                    && std::is_x86_feature_detected!("avx512bw")
                    && std::is_x86_feature_detected!("avx512vl")
                    && std::is_x86_feature_detected!("avx512bitalg")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Every set this CPU runs, the portable one first.
    pub fn available() -> Vec<Kernels> {
        [Kernels::Portable, Kernels::Avx2, Kernels::Avx512Bitalg].into_iter().filter(|k| k.is_available()).collect()
    }
}

/// Each kernel once as a generic body, then an AVX2 and a portable entry point.
macro_rules! kernels {
    ($($name:ident($($arg:ident: $ty:ty),*) -> $ret:ty = $body:ident;)*) => {
        impl Kernels {
            $(
                #[inline(always)]
                #[allow(clippy::too_many_arguments)]
                pub(super) fn $name(self, $($arg: $ty),*) -> $ret {
                    match self {
                        #[cfg(target_arch = "x86_64")]
                        // SAFETY: a matcher only holds kernels this CPU runs (Kernels::is_available:
                        // AVX2 and POPCNT for both)
                        #[allow(unsafe_code)]
                        Kernels::Avx2 | Kernels::Avx512Bitalg => unsafe { avx2::$name($($arg),*) },
                        _ => $body($($arg),*),
                    }
                }
            )*
        }
        #[cfg(target_arch = "x86_64")]
        mod avx2 {
            use super::*;
            $(
                #[target_feature(enable = "avx2,popcnt")]
                #[allow(clippy::too_many_arguments)]
                pub(super) fn $name($($arg: $ty),*) -> $ret {
                    $body($($arg),*)
                }
            )*
        }
    };
}

kernels! {
    vertical(cl: &[u64], crr: &[u64], gray: &[u8], width: usize, height: usize, p: &SgmParams, upward: bool, out: &mut [u8]) -> () = vertical_body;
    finish_row(rows: &Rows<'_>, up: &[u8], down: &[u8], p: &SgmParams, scratch: &mut RowScratch, lrow: &mut [f32]) -> () = finish_row_body;
    downward_finish(row: &FinishRow<'_>, costs: &[u8], partial: &mut [u16], p: &SgmParams, scratch: &mut FinishScratch, lrow: &mut [f32]) -> () = downward_finish_body;
    textured_row(gray: &[u8], width: usize, height: usize, threshold: u32, y: usize, texture: &mut TextureRows) -> () = textured_row_body;
    downward_paths_generic(row: &DownwardRow<'_>, p: &SgmParams, prev: &PathRow, cur: &mut PathRow, costs: &[u8], partial: &mut [u16]) -> () = downward_paths_body;
}

impl Kernels {
    /// [`census_planes_row_body`], 32 pixels a block in registers with AVX2.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn census_planes_row(
        self,
        gray: &[u8],
        valid: &[bool],
        width: usize,
        height: usize,
        y: usize,
        planes: &mut [u8],
        ok: &mut [bool],
    ) {
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a matcher only holds kernels this CPU runs (Kernels::is_available: AVX2)
            #[allow(unsafe_code)]
            Kernels::Avx2 | Kernels::Avx512Bitalg => unsafe {
                avx2_census::census_planes_row(gray, valid, width, height, y, planes, ok)
            },
            _ => census_planes_row_body(gray, valid, width, height, y, planes, ok),
        }
    }
}

impl Kernels {
    /// Whether the downward sweep's producer updates one row of paths in place (the register
    /// kernels), else it reads one and writes the other.
    pub(super) fn paths_in_place(self, p: &SgmParams) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            Kernels::Avx2 | Kernels::Avx512Bitalg => registers::takes(p),
            _ => false,
        }
    }

    /// [`downward_paths_body`] with the costs of this instruction set.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn downward_paths(
        self,
        row: &DownwardRow<'_>,
        p: &SgmParams,
        paths: &mut (PathRow, PathRow),
        costs: &[u8],
        partial: &mut [u16],
        stream: bool,
    ) {
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a matcher only holds kernels this CPU runs (Kernels::is_available): AVX2
            // and POPCNT, and for Avx512Bitalg AVX-512 F, BW, VL and BITALG
            #[allow(unsafe_code)]
            Kernels::Avx2 | Kernels::Avx512Bitalg if registers::takes(p) => unsafe {
                // row y − 1's paths become row y's in place, in the first row
                registers::producer(matches!(self, Kernels::Avx512Bitalg), row, p, &mut paths.0, costs, partial, stream)
            },
            _ => {
                if paths.1.paths[0].is_empty() {
                    // made for the register kernels (one row), then given others
                    paths.1 = PathRow::new(row.width, p.max_disparity);
                }
                self.downward_paths_generic(row, p, &paths.0, &mut paths.1, costs, partial);
                std::mem::swap(&mut paths.0, &mut paths.1);
            }
        }
    }

    /// [`costs_row_body`] with the costs of this instruction set (in registers where
    /// [`registers::takes`] the parameters).
    pub(super) fn costs_row(self, row: &DownwardRow<'_>, p: &SgmParams, costs: &mut [u8]) {
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as in downward_paths
            #[allow(unsafe_code)]
            Kernels::Avx2 | Kernels::Avx512Bitalg if registers::takes(p) => unsafe {
                registers::costs_row(matches!(self, Kernels::Avx512Bitalg), row, p, costs)
            },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above
            #[allow(unsafe_code)]
            Kernels::Avx2 | Kernels::Avx512Bitalg => unsafe { avx2_costs::costs_row(row, costs) },
            _ => costs_row_body(row, costs, costs_planar),
        }
    }
}

impl Kernels {
    /// [`downward_finish_body`], in registers where [`registers::takes`] the parameters.
    #[inline(always)]
    pub(super) fn finish_downward(
        self,
        row: &FinishRow<'_>,
        costs: &[u8],
        partial: &mut [u16],
        p: &SgmParams,
        scratch: &mut FinishScratch,
        lrow: &mut [f32],
    ) {
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a matcher only holds kernels this CPU runs (Kernels::is_available): AVX2
            // and POPCNT, and for Avx512Bitalg AVX-512 F, BW, VL and BITALG
            #[allow(unsafe_code)]
            Kernels::Avx2 | Kernels::Avx512Bitalg if registers::takes(p) => unsafe {
                registers::consumer(matches!(self, Kernels::Avx512Bitalg), row, costs, partial, p, scratch, lrow)
            },
            _ => self.downward_finish(row, costs, partial, p, scratch, lrow),
        }
    }
}

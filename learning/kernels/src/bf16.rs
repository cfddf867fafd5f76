//! The bf16 path of the matrix products: bf16 inputs, f32 accumulation, on
//! one of two units ([`Unit`]): Intel AMX tiles (`TDPBF16PS`) or AVX512-BF16
//! dot products on vector registers (`VDPBF16PS`, e.g. AMD EPYC Zen 4).
//!
//! `dst (m×n) [+]= a (m×k) · b (k×n)` with every element of `a` and `b`
//! rounded to bf16 (to nearest, ties to even: [`round`]) and every product
//! summed in f32. A product of two bf16 values is exact in f32, so the only
//! error against the f32 path is the rounding of the inputs (relative 2⁻⁹
//! each) and the order of the f32 sums (which differs between the units:
//! a seeded bf16 run is another run on the other unit).
//!
//! Layout (what the tile loads want; the dot products read the same):
//! - `a` is packed row-major, `mp` rows of `kp` bf16 values, `mp` and `kp`
//!   the rows and depth rounded up to 32 and padded with zeros, at a row
//!   stride of `kp + 32` (a stride that is a multiple of 4 KiB would put
//!   every row in the same L1 set);
//! - `b` is packed into panels of 16 columns in the "VNNI" order: panel
//!   `p` holds, for each pair of depths `(2r, 2r + 1)`, 16 columns × 2
//!   values, so one 64-byte row (a tile row, or one vector register) is
//!   `b[2r][j], b[2r+1][j]` for 16 `j`.
//!
//! Each 32 × 32 block of `dst` is one call of the unit's block kernel:
//! - tiles: the block lives in four tile registers (tmm0–3) while its two
//!   `a` tiles (tmm4–5) and two `b` tiles (tmm6–7) stream over the depth,
//!   32 at a time: four loads for four tile products;
//! - dot products: 8 rows × 32 columns at a time in 16 vector registers;
//!   per depth pair, the two panels' 64-byte rows are loaded once and each
//!   row's pair of `a` values is broadcast to all 16 lanes: 2 loads and 8
//!   broadcasts for 16 `VDPBF16PS` (each lane `acc += a₀b₀ + a₁b₁`).
//!
//! Blocks of rows run in parallel when the product is large; every block
//! is computed the same way whichever thread runs it, so results do not
//! depend on the thread count.
//!
//! Tiles need the CPU (`amx-tile`, `amx-bf16`) and, on Linux, the
//! process's permission to use their register state, asked for once with
//! `arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA)`; the dot products
//! need `avx512f` and `avx512bf16`: [`unit()`].
#![allow(unsafe_code)]

use crate::scratch::scratch;
use rayon::prelude::*;
use std::arch::asm;
use std::cell::Cell;
use std::mem::MaybeUninit;
use std::sync::OnceLock;

/// Rows and columns of a block of `dst` (two tiles each way).
const BLOCK: usize = 32;
/// bf16 values of depth per tile product.
const DEPTH: usize = 32;
/// Columns per `b` panel (one tile).
const PANEL: usize = 16;

/// The hardware that runs the bf16 products.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// Intel AMX tiles (`TDPBF16PS`), preferred where present.
    Tiles,
    /// AVX512-BF16 dot products on vector registers (`VDPBF16PS`).
    Dot,
}

impl Unit {
    /// The name reports use: `"AMX-BF16"` or `"AVX512-BF16"`.
    pub fn name(self) -> &'static str {
        match self {
            Unit::Tiles => "AMX-BF16",
            Unit::Dot => "AVX512-BF16",
        }
    }
}

/// The unit this machine runs bf16 products on: AMX tiles where the CPU
/// has them and the OS lets this process use them, else AVX512-BF16, else none.
pub fn unit() -> Option<Unit> {
    static UNIT: OnceLock<Option<Unit>> = OnceLock::new();
    *UNIT.get_or_init(|| {
        if cpu_has_amx_bf16() && os_grants_tile_data() {
            Some(Unit::Tiles)
        } else if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512bf16")
        {
            Some(Unit::Dot)
        } else {
            None
        }
    })
}

/// This machine's unit, for a product asked for in bf16.
fn machine_unit() -> Unit {
    unit().expect("bf16 products need AMX tiles or AVX512-BF16 (check Precision::Bf16.supported() first)")
}

/// Whether this machine can run `unit` (an AMX machine may have AVX512-BF16 too).
fn has(wanted: Unit) -> bool {
    match wanted {
        Unit::Tiles => unit() == Some(Unit::Tiles),
        Unit::Dot => has_avx512_bf16(),
    }
}

fn has_avx512_bf16() -> bool {
    std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512bf16")
}

/// Whether this machine runs bf16 products at all.
pub fn available() -> bool {
    unit().is_some()
}

fn cpu_has_amx_bf16() -> bool {
    // CPUID leaf 7, sub-leaf 0: EDX bit 22 is AMX-BF16, bit 24 AMX-TILE.
    let edx = std::arch::x86_64::__cpuid_count(7, 0).edx;
    edx & (1 << 22) != 0 && edx & (1 << 24) != 0
}

fn os_grants_tile_data() -> bool {
    const ARCH_REQ_XCOMP_PERM: libc::c_long = 0x1023;
    const XFEATURE_XTILEDATA: libc::c_long = 18;
    // SAFETY: this request only asks the kernel for a permission; it reads
    // and writes no memory of ours. It fails (non-zero) on kernels without AMX support.
    unsafe { libc::syscall(libc::SYS_arch_prctl, ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA) == 0 }
}

/// `x` rounded to bf16 (to nearest, ties to even), as its bits; a NaN stays a NaN.
#[inline(always)]
// The casts keep bits 16–31 of a u32: they fit in a u16.
#[allow(clippy::cast_possible_truncation)]
pub fn round(x: f32) -> u16 {
    let b = x.to_bits();
    if x.is_nan() {
        // Keep the sign and set the quiet bit: truncation alone could clear every payload bit.
        return ((b >> 16) | 0x40) as u16;
    }
    (b.wrapping_add(0x7fff + ((b >> 16) & 1)) >> 16) as u16
}

#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2+fma"))]
fn round_slice(src: &[f32], dst: &mut [u16]) {
    dst.iter_mut().zip(src).for_each(|(d, s)| *d = round(*s));
}

/// The 64-byte tile configuration (palette 1), as `LDTILECFG` reads it:
/// every tile 16 rows of 64 bytes.
#[repr(C, align(64))]
struct TileConfig {
    palette: u8,
    start_row: u8,
    reserved: [u8; 14],
    colsb: [u16; 16],
    rows: [u8; 16],
}

const CONFIG: TileConfig = {
    let mut c = TileConfig { palette: 1, start_row: 0, reserved: [0; 14], colsb: [0; 16], rows: [0; 16] };
    let mut t = 0;
    while t < 8 {
        c.colsb[t] = 64;
        c.rows[t] = 16;
        t += 1;
    }
    c
};

/// The tile state of this thread, configured for the kernel while it lives.
struct Tiles;

impl Tiles {
    /// # Safety
    /// [`available`] must have returned true.
    unsafe fn configure() -> Self {
        // SAFETY: AMX is available (the caller's contract); CONFIG is a valid palette-1 configuration.
        unsafe { asm!("ldtilecfg [{}]", in(reg) &CONFIG, options(nostack, readonly)) };
        Tiles
    }
}

impl Drop for Tiles {
    fn drop(&mut self) {
        // Back to the initial state: the OS then need not save tile data on a switch.
        // SAFETY: tiles were configured by `configure`.
        unsafe { asm!("tilerelease", options(nostack, nomem)) };
    }
}

/// One 32 × 32 block on the tiles: `out (32 rows at a stride of ldo
/// values) = a_rows · b_panels` over depth `kp`.
///
/// # Safety
/// Tiles configured ([`Tiles`]); `a` points to 32 rows of `kp` bf16 values
/// (row stride `lda`), `b0` and `b1` each to a panel of `kp · 16` values,
/// `out` to 32 rows of 32 writable f32 values at a stride of `ldo`; `kp` a
/// multiple of 32.
#[inline]
unsafe fn tile_block(
    a: *const u16,
    (kp, lda): (usize, usize),
    b0: *const u16,
    b1: *const u16,
    (out, ldo): (*mut f32, usize),
) {
    // SAFETY: every load reads 16 rows of 64 bytes inside the ranges the
    // caller vouches for; the stores write 4 × 16 rows of 64 bytes of `out`.
    unsafe {
        asm!("tilezero tmm0", "tilezero tmm1", "tilezero tmm2", "tilezero tmm3", options(nostack, nomem));
        let a1 = a.add(PANEL * lda);
        for d in (0..kp).step_by(DEPTH) {
            asm!(
                "tileloadd tmm4, [{a0} + {sa} * 1]",
                "tileloadd tmm5, [{a1} + {sa} * 1]",
                "tileloadd tmm6, [{b0} + {sb} * 1]",
                "tileloadd tmm7, [{b1} + {sb} * 1]",
                "tdpbf16ps tmm0, tmm4, tmm6",
                "tdpbf16ps tmm1, tmm4, tmm7",
                "tdpbf16ps tmm2, tmm5, tmm6",
                "tdpbf16ps tmm3, tmm5, tmm7",
                a0 = in(reg) a.add(d),
                a1 = in(reg) a1.add(d),
                // A tile of a panel covers 16 depth pairs of 16 × 2 values.
                b0 = in(reg) b0.add(d * PANEL),
                b1 = in(reg) b1.add(d * PANEL),
                sa = in(reg) lda * 2,
                sb = in(reg) 64usize,
                options(nostack, readonly),
            );
        }
        asm!(
            "tilestored [{o0} + {s} * 1], tmm0",
            "tilestored [{o1} + {s} * 1], tmm1",
            "tilestored [{o2} + {s} * 1], tmm2",
            "tilestored [{o3} + {s} * 1], tmm3",
            o0 = in(reg) out,
            o1 = in(reg) out.add(PANEL),
            o2 = in(reg) out.add(PANEL * ldo),
            o3 = in(reg) out.add(PANEL * ldo + PANEL),
            s = in(reg) ldo * 4,
            options(nostack),
        );
    }
}

/// Rows of a block the dot-product kernel holds at once (2 × 8 accumulators).
const DOT_ROWS: usize = 8;

/// One 32 × 32 block on AVX512-BF16 dot products; the same contract as
/// [`tile_block`], with `avx512f` and `avx512bf16` in place of the tiles,
/// except that only the first `height` rows (rounded up to 8) are computed
/// and stored: a batch of one ownship costs one group of rows, not 32.
///
/// # Safety
/// The CPU has `avx512f` and `avx512bf16`; the pointers as for [`tile_block`].
#[target_feature(enable = "avx512f,avx512bf16")]
unsafe fn dot_block(
    height: usize,
    a: *const u16,
    (kp, lda): (usize, usize),
    b0: *const u16,
    b1: *const u16,
    (out, ldo): (*mut f32, usize),
) {
    use std::arch::x86_64::{
        __m512bh, _mm512_dpbf16_ps, _mm512_loadu_si512, _mm512_set1_epi32, _mm512_setzero_ps,
        _mm512_storeu_ps,
    };
    for g in (0..height.min(BLOCK)).step_by(DOT_ROWS) {
        let mut acc = [_mm512_setzero_ps(); 2 * DOT_ROWS];
        for r in 0..kp / 2 {
            // SAFETY: pair r of a panel is its 32 values at r · 32 (r < kp / 2),
            // and row g + i < 32 of `a` holds kp values from a + (g + i) · lda.
            // The transmutes reinterpret 512 bits of bf16 pairs as the
            // intrinsics' bf16 vector type.
            unsafe {
                let vb0: __m512bh = std::mem::transmute(_mm512_loadu_si512(b0.add(r * 2 * PANEL).cast()));
                let vb1: __m512bh = std::mem::transmute(_mm512_loadu_si512(b1.add(r * 2 * PANEL).cast()));
                for i in 0..DOT_ROWS {
                    let pair = a.add((g + i) * lda + 2 * r).cast::<i32>().read_unaligned();
                    let va: __m512bh = std::mem::transmute(_mm512_set1_epi32(pair));
                    acc[2 * i] = _mm512_dpbf16_ps(acc[2 * i], va, vb0);
                    acc[2 * i + 1] = _mm512_dpbf16_ps(acc[2 * i + 1], va, vb1);
                }
            }
        }
        for (i, pair) in acc.chunks_exact(2).enumerate() {
            // SAFETY: row g + i of `out` holds 32 writable values from out + (g + i) · ldo.
            unsafe {
                let row = out.add((g + i) * ldo);
                _mm512_storeu_ps(row, pair[0]);
                _mm512_storeu_ps(row.add(PANEL), pair[1]);
            }
        }
    }
}

/// One 32 × 32 block on `unit` (see [`tile_block`] for the operands), of
/// which the first `height` rows are used (the others may be left unwritten).
///
/// # Safety
/// `unit` is this machine's ([`unit()`]), its tiles configured when it is
/// [`Unit::Tiles`]; the pointers as for [`tile_block`].
#[inline]
unsafe fn block(
    unit: Unit,
    height: usize,
    a: *const u16,
    (kp, lda): (usize, usize),
    b0: *const u16,
    b1: *const u16,
    (out, ldo): (*mut f32, usize),
) {
    // SAFETY: the caller's contract, for either unit.
    unsafe {
        match unit {
            Unit::Tiles => tile_block(a, (kp, lda), b0, b1, (out, ldo)),
            Unit::Dot => dot_block(height, a, (kp, lda), b0, b1, (out, ldo)),
        }
    }
}

/// A strided operand: element (i, j) is `data[i·rs + j·cs]`.
#[derive(Clone, Copy)]
pub struct Strided<'a> {
    pub data: &'a [f32],
    pub rs: usize,
    pub cs: usize,
}

/// `a` (m × k) packed row-major into `out` (`mp` rows at stride `lda`, zero padded).
/// The padding rows written are those the unit reads: up to `read` (the
/// rest of the `mp` rows is left as it was).
fn pack_rows(
    a: Strided<'_>,
    (m, k): (usize, usize),
    (mp, lda): (usize, usize),
    read: usize,
    out: &mut Vec<u16>,
) {
    // Every packer writes every element it reads, padding included: no memset.
    let out = scratch(out, mp * lda);
    out[m * lda..read * lda].fill(0);
    let rows = out[..m * lda].chunks_exact_mut(lda);
    if a.cs == 1 {
        for (i, row) in rows.enumerate() {
            round_slice(&a.data[i * a.rs..i * a.rs + k], &mut row[..k]);
            row[k..].fill(0);
        }
        return;
    }
    rows.for_each(|row| row[k..].fill(0));
    for j0 in (0..k).step_by(PANEL) {
        let width = PANEL.min(k - j0);
        if a.rs == 1 {
            // A transposed operand (a weight gradient's `dzᵀ`): each of its
            // columns is a contiguous row of `dz`. 16 columns at a time,
            // `T_ROWS` rows of `out` at a time: the columns rounded in one
            // vector pass each, then transposed through L1.
            let mut t = [0u16; PANEL * T_ROWS];
            for i0 in (0..m).step_by(T_ROWS) {
                let h = T_ROWS.min(m - i0);
                for (c, tc) in t.chunks_exact_mut(T_ROWS).enumerate().take(width) {
                    let at = (j0 + c) * a.cs + i0;
                    round_slice(&a.data[at..at + h], &mut tc[..h]);
                }
                for i in 0..h {
                    let dst = &mut out[(i0 + i) * lda + j0..(i0 + i) * lda + j0 + width];
                    dst.iter_mut().enumerate().for_each(|(c, d)| *d = t[c * T_ROWS + i]);
                }
            }
        } else {
            for j in j0..j0 + width {
                (0..m).for_each(|i| out[i * lda + j] = round(a.data[i * a.rs + j * a.cs]));
            }
        }
    }
}

/// Rows of `out` a transposed operand is packed into at a time (its
/// rounded columns, 16 × `T_ROWS` values, stay in L1).
const T_ROWS: usize = 256;

/// `b` (k × n) packed into VNNI panels of 16 columns (`np / 16` panels of
/// `kp · 16`): in panel `p`, the 32 values at `r · 32` are
/// `b[2r][16p + t], b[2r + 1][16p + t]` for `t` in 0..16.
fn pack_panels(b: Strided<'_>, (k, n): (usize, usize), (kp, np): (usize, usize), out: &mut Vec<u16>) {
    let out = scratch(out, kp * np);
    let pairs = k.div_ceil(2);
    if b.cs == 1 {
        // Rows of b contiguous (an activation): each pair of rows interleaved
        // into every panel in one pass; then the padding.
        for r in 0..pairs {
            let (d0, d1) = (2 * r, 2 * r + 1);
            let row0 = &b.data[d0 * b.rs..d0 * b.rs + n];
            interleave(
                row0,
                (d1 < k).then(|| &b.data[d1 * b.rs..d1 * b.rs + n]),
                &mut out[r * 2 * PANEL..],
                kp,
            );
        }
    }
    for (p, panel) in out.chunks_exact_mut(kp * PANEL).enumerate() {
        let (j0, width) = (p * PANEL, PANEL.min(n.saturating_sub(p * PANEL)));
        panel[pairs * 2 * PANEL..].fill(0);
        if b.cs == 1 && width == PANEL {
            continue; // interleaved above, no padding columns
        }
        for (r, pair) in panel.chunks_exact_mut(2 * PANEL).enumerate().take(pairs) {
            let (d0, d1) = (2 * r, 2 * r + 1);
            pair[2 * width..].fill(0);
            if b.cs != 1 {
                let at = |d: usize, j: usize| b.data[d * b.rs + j * b.cs];
                for t in 0..width {
                    pair[2 * t] = round(at(d0, j0 + t));
                    pair[2 * t + 1] = if d1 < k { round(at(d1, j0 + t)) } else { 0 };
                }
            }
        }
    }
}

/// Rows `row0` and `row1` (0 without it) of one depth pair, rounded and
/// interleaved into every panel: for column `j`, panel `j / 16` of
/// `out` (panels `kp · 16` apart) gets `round(row0[j]), round(row1[j])` at
/// `2 · (j % 16)`.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl", "x86_64+avx2+fma"))]
fn interleave(row0: &[f32], row1: Option<&[f32]>, out: &mut [u16], kp: usize) {
    for (p, c0) in row0.chunks(PANEL).enumerate() {
        let pair = &mut out[p * kp * PANEL..p * kp * PANEL + 2 * c0.len()];
        match row1 {
            Some(row1) => {
                let c1 = &row1[p * PANEL..p * PANEL + c0.len()];
                pair.chunks_exact_mut(2).zip(c0.iter().zip(c1)).for_each(|(q, (x, y))| {
                    q[0] = round(*x);
                    q[1] = round(*y);
                });
            }
            None => pair.chunks_exact_mut(2).zip(c0).for_each(|(q, x)| {
                q[0] = round(*x);
                q[1] = 0;
            }),
        }
    }
}

thread_local! {
    /// The packed operands of this thread's last product (reused: no allocation once grown).
    static PACKED: Cell<(Vec<u16>, Vec<u16>)> = const { Cell::new((Vec::new(), Vec::new())) };
}

/// Multiply-adds (of the padded product) from which blocks of rows run in parallel.
const PARALLEL_MACS: usize = 1 << 22;

/// A `b` operand packed once (a weight that many products share).
#[derive(Debug, Clone)]
pub struct Panels {
    data: Vec<u16>,
    k: usize,
    n: usize,
}

impl Panels {
    /// `b` (k × n) in VNNI panels.
    pub fn of(b: Strided<'_>, (k, n): (usize, usize)) -> Self {
        let mut data = Vec::new();
        pack_panels(b, (k, n), (depth(k), n.next_multiple_of(BLOCK)), &mut data);
        Self { data, k, n }
    }
}

fn depth(k: usize) -> usize {
    k.max(1).next_multiple_of(DEPTH)
}

/// `dst (m×n, row-major) [+]= a·b` in bf16 tiles with f32 accumulation.
///
/// The caller has checked that `a` and `b` fit `m × k` and `k × n`, that
/// `dst` holds `m · n` values, and that [`available`] is true.
pub fn matmul(
    dst: &mut [f32],
    (m, n, k): (usize, usize, usize),
    a: Strided<'_>,
    b: Strided<'_>,
    accumulate: bool,
) {
    matmul_any(as_uninit(dst), (m, n, k), a, b, accumulate);
}

/// `dst = a·b` into memory not yet written (a fresh output): every one of
/// its `m · n` values is written, none read. Checked as [`matmul`].
pub fn matmul_uninit(
    dst: &mut [MaybeUninit<f32>],
    (m, n, k): (usize, usize, usize),
    a: Strided<'_>,
    b: Strided<'_>,
) {
    matmul_any(dst, (m, n, k), a, b, false);
}

/// `dst` seen as possibly uninitialised memory: the products only ever
/// store initialised values into it, so it stays initialised.
fn as_uninit(dst: &mut [f32]) -> &mut [MaybeUninit<f32>] {
    // SAFETY: MaybeUninit<f32> has f32's layout; writes through the view
    // are of initialised f32 values only (see `matmul_packed`).
    unsafe { &mut *(std::ptr::from_mut(dst) as *mut [MaybeUninit<f32>]) }
}

/// [`matmul`] on `dst`, initialised when `accumulate`.
fn matmul_any(
    dst: &mut [MaybeUninit<f32>],
    (m, n, k): (usize, usize, usize),
    a: Strided<'_>,
    b: Strided<'_>,
    accumulate: bool,
) {
    // Taken out, not borrowed: a thread waiting on its bands may run another
    // product (rayon steals work), which then packs into fresh buffers.
    let (ap, mut bp) = PACKED.take();
    let len = depth(k) * n.next_multiple_of(BLOCK);
    pack_panels(b, (k, n), (depth(k), n.next_multiple_of(BLOCK)), &mut bp);
    let ap = matmul_packed(machine_unit(), dst, m, a, (&bp[..len], k, n), accumulate, ap);
    PACKED.set((ap, bp));
}

/// `dst (m×n) [+]= a·b` with `b` packed beforehand.
pub fn matmul_panels(dst: &mut [f32], m: usize, a: Strided<'_>, b: &Panels, accumulate: bool) {
    let (ap, bp) = PACKED.take();
    let ap = matmul_packed(machine_unit(), as_uninit(dst), m, a, (&b.data, b.k, b.n), accumulate, ap);
    PACKED.set((ap, bp));
}

/// The product on packed panels `bp` of a `k × n` operand; `ap` is the
/// buffer `a` is packed into, handed back for reuse. Every value of `dst`
/// is written (with an initialised f32); it is read only when `accumulate`,
/// when the caller vouches it is initialised.
/// The product runs on `unit`, which this machine must have (the tests
/// name one; every other caller [`machine_unit`]).
fn matmul_packed(
    unit: Unit,
    dst: &mut [MaybeUninit<f32>],
    m: usize,
    a: Strided<'_>,
    (bp, k, n): (&[u16], usize, usize),
    accumulate: bool,
    mut ap: Vec<u16>,
) -> Vec<u16> {
    assert!(has(unit), "bf16 products on {}: this machine has not got it", unit.name());
    let dst = &mut dst[..m * n];
    if m == 0 || n == 0 {
        return ap;
    }
    let (mp, np, kp) = (m.next_multiple_of(BLOCK), n.next_multiple_of(BLOCK), depth(k));
    assert_eq!(bp.len(), kp * np, "packed panels of another shape");
    let lda = kp + DEPTH;
    // The tiles read every row of a band; the dot products the groups of 8 that hold rows.
    let read = if unit == Unit::Tiles { mp } else { m.next_multiple_of(DOT_ROWS) };
    pack_rows(a, (m, k), (mp, lda), read, &mut ap);
    {
        let ap = &ap[..];
        // One band: BLOCK rows of dst, all its column blocks.
        let band = |(band, rows): (usize, &mut [MaybeUninit<f32>])| {
            let mut out = [0.0f32; BLOCK * BLOCK];
            // SAFETY: `unit` is this machine's: with tiles, AMX is available.
            let _tiles = (unit == Unit::Tiles).then(|| unsafe { Tiles::configure() });
            let a_rows = &ap[band * BLOCK * lda..(band + 1) * BLOCK * lda];
            let height = rows.len() / n;
            for jb in (0..np).step_by(BLOCK) {
                let (p0, p1) = (&bp[jb * kp..(jb + PANEL) * kp], &bp[(jb + PANEL) * kp..(jb + BLOCK) * kp]);
                let width = BLOCK.min(n - jb);
                if !accumulate && height == BLOCK && width == BLOCK {
                    // A whole block of dst: the tiles are stored into it directly.
                    let at = rows[jb..(BLOCK - 1) * n + jb + BLOCK].as_mut_ptr().cast::<f32>();
                    // SAFETY: as below, and `at` spans 32 rows of 32 values at stride n.
                    unsafe {
                        block(unit, BLOCK, a_rows.as_ptr(), (kp, lda), p0.as_ptr(), p1.as_ptr(), (at, n))
                    };
                    continue;
                }
                // SAFETY: a_rows holds 32 rows of lda ≥ kp values, p0 and p1 one
                // panel of kp·16 values each (the slices are bounds-checked),
                // out 32 × 32 values; kp is a multiple of 32.
                unsafe {
                    block(
                        unit,
                        height,
                        a_rows.as_ptr(),
                        (kp, lda),
                        p0.as_ptr(),
                        p1.as_ptr(),
                        (out.as_mut_ptr(), BLOCK),
                    )
                };
                for (r, row) in rows.chunks_exact_mut(n).enumerate().take(height) {
                    let (d, v) = (&mut row[jb..jb + width], &out[r * BLOCK..r * BLOCK + width]);
                    d.iter_mut().zip(v).for_each(|(d, v)| {
                        // SAFETY: with `accumulate` the caller vouches dst is initialised.
                        let before = if accumulate { unsafe { d.assume_init_read() } } else { 0.0 };
                        *d = MaybeUninit::new(if accumulate { before + v } else { *v });
                    });
                }
            }
        };
        if mp * np * kp >= PARALLEL_MACS && mp > BLOCK {
            dst.par_chunks_mut(BLOCK * n).enumerate().for_each(band);
        } else {
            dst.chunks_mut(BLOCK * n).enumerate().for_each(band);
        }
    }
    ap
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every unit this machine has (on an AMX machine with AVX512-BF16,
    /// both: the dot products are tested there too, though never picked),
    /// on bf16-exact operands whose products and sums are exact in f32:
    /// each unit gives the exact product, whatever its order of sums.
    /// Shapes off the blocks (one row, 5, 33, 70 rows; depths 10, 40;
    /// widths 3, 17, 40) and accumulation are covered.
    #[test]
    #[allow(clippy::print_stderr, clippy::cast_precision_loss)]
    fn every_unit_here_gives_the_exact_product() {
        let units: Vec<Unit> = [Unit::Tiles, Unit::Dot].into_iter().filter(|u| has(*u)).collect();
        if units.is_empty() {
            eprintln!("skipped: no bf16 unit here");
            return;
        }
        // Small integers times powers of two: exact in bf16, their sums exact in f32.
        let value = |i: usize, salt: usize| ((i * 7 + salt * 13) % 9) as f32 - 4.0;
        for unit in units {
            for (m, k, n) in [(1, 10, 3), (5, 40, 17), (33, 10, 40), (70, 40, 3)] {
                let a: Vec<f32> = (0..m * k).map(|i| value(i, 1) * 0.5).collect();
                let b: Vec<f32> = (0..k * n).map(|i| value(i, 2) * 0.25).collect();
                let want: Vec<f32> = (0..m * n)
                    .map(|ij| (0..k).map(|d| a[(ij / n) * k + d] * b[d * n + ij % n]).sum())
                    .collect();
                let panels = Panels::of(Strided { data: &b, rs: n, cs: 1 }, (k, n));
                let a = Strided { data: &a, rs: k, cs: 1 };
                for accumulate in [false, true] {
                    let mut dst = vec![1.0f32; m * n];
                    matmul_packed(
                        unit,
                        as_uninit(&mut dst),
                        m,
                        a,
                        (&panels.data, k, n),
                        accumulate,
                        Vec::new(),
                    );
                    let want: Vec<f32> = want.iter().map(|w| if accumulate { w + 1.0 } else { *w }).collect();
                    assert_eq!(dst, want, "{unit:?}, {m} × {k} × {n}, accumulate {accumulate}");
                }
            }
        }
    }
}

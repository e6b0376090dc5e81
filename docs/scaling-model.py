#!/usr/bin/env python3
"""Scaling model of issue #11: mpmice on 10^2-10^4 MPI ranks, and the load balance of the
pressurized cylinder under rank cuts.  Pure Python 3 (standard library only).

    python3 docs/scaling-model.py                       # every table of docs/scaling.md
    python3 docs/scaling-model.py --bench docs/scaling-bench.jsonl   # rates from raw runs
    python3 docs/scaling-model.py --rate ice_3d=3.0e6   # override one measured rate

What is measured and what is predicted:
  * MEASURED (inputs, below): per-core compute rates from `mpmice bench --threads 1` on the
    2-vCPU development machine; the cylinder's 1-core step time and its callgrind
    instruction counts at two solid sizes.
  * ASSUMED (inputs, below): the network, the pack rate, the halo f64 counts of the design
    note (table 1.2; not yet counted by an implementation), the migration fraction.
  * PREDICTED (output): weak and strong efficiencies, halo bytes, the cylinder's
    load-balance efficiency.  Nothing here has been run on more than one rank.

Model, per step and rank, for a cubic block of n^3 cells (3D, 1 rank per core):
  T_comp = n^3 M c_mat + N_p c_p (1 + x)
           x: the per-tile id sort of D2 (design section 2), or the redundant P2G of D1's
           ghost particles (P2G share of the step x ghost particles / own particles)
  T_comm = rounds ALPHA + messages O_MSG + B / BW + 2 B / PACK + allreduce(P)
           B: halo bytes sent per rank and step; PACK covers pack and unpack of B each
  weak E   = n^3 M c_mat + N_p c_p (1 rank, no halo)  /  (T_comp + T_comm)
  strong E = T_1 / (P T_P) for a fixed global N^3, n = N / P^(1/3)
"""
import argparse
import bisect
import json
import math
import statistics
import sys

# ----------------------------------------------------------------------------------------
# INPUTS: network (assumed: an HDR InfiniBand cluster, design note section 5)
# ----------------------------------------------------------------------------------------
ALPHA = 1.5e-6  # s, point-to-point latency per round of concurrent messages
O_MSG = 1.0e-6  # s, software cost per message (post + complete)
BW = 1.5e9  # B/s per rank: 25 GB/s NIC per 64-core node, 4x4x4 ranks per node
PACK = 4.0e9  # B/s per core, pack and unpack (x faces are strided gathers)
ALLREDUCE_OVERHEAD = 2.0e-6  # s, allreduce(P) = 2 ALPHA log2(P) + this
SENSITIVITY_NET = dict(alpha=2.0e-6, bw=0.75e9)  # HDR100: 12.5 GB/s per 64-core node

RANKS = (100, 1000, 10000)
WEAK_BLOCKS = (32, 64, 128)

# ----------------------------------------------------------------------------------------
# INPUTS: measured per-core rates, `mpmice bench <scene> ... --threads 1`, 9 alternating
# rounds of the 6 runs (raw records: docs/scaling-bench.jsonl).  (median, min, max); MPM in particle-steps/s,
# ICE in cell-steps/s of the two-gas benchmark (2 materials per cell).
# ----------------------------------------------------------------------------------------
RATES = {
    "mpm_linear_2d": (11510254.659110967, 8964420.493625898, 20845843.428448018),
    "mpm_linear_3d": (5537143.4556635115, 4796801.473805542, 9920812.90428848),
    "mpm_gimp_2d": (7008387.9736471595, 4088059.8805291285, 11290746.840574976),
    "mpm_gimp_3d": (2543681.8371949075, 1595111.1113335018, 4265936.708238916),
    "ice_2d": (4149683.1656852714, 2525780.851749391, 5860015.449580756),
    "ice_3d": (2373820.7802921007, 1181494.6874798052, 3798031.131033094),
}
# median share of "1 particles to grid" in the MPM step (bench step_share), for D1's
# redundant P2G on ghost particles
P2G_SHARE = {"linear": 0.361, "gimp": 0.492}
# which bench run gives which rate (the --bench reader and the table of commands)
BENCH_RUNS = {
    "mpm_linear_2d": "bench-block --set resolution=512 --steps 100",
    "mpm_linear_3d": "bench-block-3d --set resolution=64 --steps 50",
    "mpm_gimp_2d": "bench-block --set resolution=512 --set shape_function=gimp --steps 60",
    "mpm_gimp_3d": "bench-block-3d --set resolution=64 --set shape_function=gimp --steps 30",
    "ice_2d": "bench-gas --set resolution=512 --steps 40",
    "ice_3d": "bench-gas-3d --set resolution=64 --steps 30",
}
ICE_BENCH_MATERIALS = 2

# ----------------------------------------------------------------------------------------
# INPUTS: halo f64 counts per ghost cell and step (design note table 1.2), 3D
# ----------------------------------------------------------------------------------------
# >>> HALO-BYTES: measured by the ICE decomposition (summary.json "halo"; docs/scaling.md §2).
# >>> Bytes per face ghost cell and step for 2 fluids at 2nd order (None: the design's count).
ICE_HALO_BYTES_PER_GHOST_CELL = 320  # measured: 40 f64 (E1 12, E2 2, E3 12, E4 14), bench-gas 1024² on 2 ranks


def ice_halo_f64(fluids, order=2):
    """E1 state 6 M_f, E2 pressure 1, E3 Lagrangian state 6 M_f, E4 donor slopes 7 M_f."""
    return 6 * fluids + 1 + 6 * fluids + (7 * fluids if order == 2 else 0)


ICE_ROUNDS = 4  # E1..E4, 6 face messages each
COUPLING_F64 = (6, 4)  # C0 solid state M, u, T, v; C1 dV/dt, dT/dt; per solid and ghost
COUPLING_ROUNDS = 2
NODE_PARTIALS_F64 = 8  # N1 per shared node (m, mv, f)
NODE_FINALS_F64 = 6  # N2 per shared node (a, v*)
SHARED_NODE_PLANES = {"linear": 1, "gimp": 3}  # per axis at a cut
GHOST_PARTICLE_LAYERS = {"linear": 1, "gimp": 2}  # D1: cell layers of ghost particles
GHOST_PARTICLE_F64 = 18  # D1: x, v, m, V, sigma (D x D), id
MIGRANT_F64 = 33  # M1: x, v, m, V, V0, F, sigma, x0, T, id
MIGRATING = 0.05  # share of a face layer's particles that leave per step
TILE = 16  # MPM tile edge (cells), D2
TILE_ID_SORT = 0.02  # D2: per-tile id order, share of an MPM step (design section 2)
PARTICLES_PER_CELL = 8  # 2 per axis in 3D


# ----------------------------------------------------------------------------------------
# INPUTS: the pressurized cylinder (`mpmice show cylinder`, scenarios/src/scenes/coupled.rs)
# ----------------------------------------------------------------------------------------
CYL_EXTENT = 1.2  # m, square domain [0, 1.2]^2 (2D)
CYL_RADII = (0.5, 1.0)  # steel annulus about the origin (a quarter lies in the domain)
CYL_PPC = 2  # particles_per_cell per axis (steel): 4 lattice sub-cells per cell
CYL_SAMPLES = 16  # samples per axis of a cut sub-cell (clipped fill, 2D)
CYL_MATERIALS = 3  # steel + 2 gases, each with a cell-centred state in every cell
CYL_RESOLUTIONS = (48, 192, 384)  # default and finer (cells per axis)
CYL_RANK_GRIDS = ((2, 2), (4, 4), (8, 8))
CYL_GRANULES = (1, TILE)  # cuts on multiples of 1 cell (ICE) and of the MPM tile
UINTAH_WEIGHTS = (1.0, 1.25)  # DynamicLoadBalancer: cellCost 1, particleCost 1.25
LB_TARGET = (16, 0.85)  # issue #11: E >= 0.85 at 16 ranks
# measured 1-core step of `mpmice bench cylinder --set resolution=R --steps 40 --threads 1`
# (s per step: median, min, max of 3 runs) and the median share of its particle sets, a
# check of the modelled 1-core step
CYL_MEASURED_STEP = {48: (6.87e-3, 5.79e-3, 7.49e-3), 192: (90.38e-3, 89.85e-3, 94.71e-3)}
CYL_MEASURED_PARTICLE_SHARE = {48: 0.231, 192: 0.204}
# callgrind instruction totals (repeatable) of `mpmice bench cylinder --set resolution=96
# --steps S --threads 1` for S = 5 and 15, with the steel's outer radius 1.0 (default) and
# 0.75 (`--set materials.0.regions.0.shape.outer_radius=0.75 --set
# materials.1.regions.1.shape.radius=0.75`): same cells, fewer particles, so
# I_step = N_cells a + N_p b gives the cylinder's own marginal cost of a particle, b
# (with the extra cell work of the cells it fills), against a cell's, a
CYL_CALLGRIND = {
    "resolution": 96,
    "steps": (5, 15),
    1.0: (995091984, 1814241333),
    0.75: (794521263, 1432495032),
}
PARTICLE_SETS = ("1 particles to grid", "13 advect solids")


# ----------------------------------------------------------------------------------------
# the cost model
# ----------------------------------------------------------------------------------------
def cost_per_material_cell(rates, dim):
    return 1.0 / (rates[f"ice_{dim}d"][0] * ICE_BENCH_MATERIALS)


def cost_per_particle(rates, dim, shape):
    return 1.0 / rates[f"mpm_{shape}_{dim}d"][0]


class Case:
    """A problem: M_f fluids, M_s solids in the share `solid` of the cells, MPM `shape`,
    MPM distribution `mpm` ("D2" tile partial sums, "D1" ghost particles)."""

    def __init__(self, name, fluids=0, solids=0, solid=0.0, shape="linear", mpm="D2"):
        self.name, self.fluids, self.solids, self.solid = name, fluids, solids, solid
        self.shape, self.mpm = shape, mpm

    def materials_per_cell(self):
        return self.fluids + self.solids if self.fluids else 0


def allreduce(p, alpha):
    return 2 * alpha * math.log2(max(p, 2)) + ALLREDUCE_OVERHEAD


def pure_compute(case, n, c_mat, c_p):
    """1 rank, no halo: n^3 M c_mat + N_p c_p."""
    return n**3 * case.materials_per_cell() * c_mat + n**3 * PARTICLES_PER_CELL * case.solid * c_p


def ice_halo(case, n):
    """(f64 sent, rounds, messages) of the ICE and coupling exchanges of an n^3 block."""
    if not case.fluids:
        return 0.0, 0, 0
    face = 6 * n * n
    if ICE_HALO_BYTES_PER_GHOST_CELL is not None:
        f64 = face * ICE_HALO_BYTES_PER_GHOST_CELL / 8  # every ICE case here has 2 fluids
    else:
        f64 = face * ice_halo_f64(case.fluids)
    rounds = ICE_ROUNDS
    if case.solids:
        f64 += face * sum(COUPLING_F64) * case.solids
        rounds += COUPLING_ROUNDS
    return f64, rounds, 6 * rounds


def mpm_halo(case, n):
    """(f64 sent, rounds, messages, redundant-compute share) of the MPM exchanges."""
    if not case.solid:
        return 0.0, 0, 0, 0.0
    face = 6 * n * n
    ppc = PARTICLES_PER_CELL * case.solid
    f64 = face * ppc * MIGRATING * MIGRANT_F64  # M1, to 26 neighbours
    rounds, msgs = 1, 26
    if case.mpm == "D1":
        layers = GHOST_PARTICLE_LAYERS[case.shape]
        f64 += face * layers * ppc * GHOST_PARTICLE_F64
        rounds, msgs = rounds + 1, msgs + 26
        extra = P2G_SHARE[case.shape] * 6 * layers / n
    else:
        planes = SHARED_NODE_PLANES[case.shape]
        per_node = NODE_PARTIALS_F64 * (1 + 2 / TILE) + NODE_FINALS_F64
        f64 += 3 * planes * n * n * case.solid * per_node  # N1 + N2, 26 neighbours each
        rounds, msgs = rounds + 2, msgs + 52
        extra = TILE_ID_SORT
    return f64, rounds, msgs, extra


def step_time(case, n, p, c_mat, c_p, alpha=ALPHA, bw=BW):
    """(compute s, communication s, halo bytes, messages) of one step on one rank."""
    f_ice, r_ice, m_ice = ice_halo(case, n)
    f_mpm, r_mpm, m_mpm, extra = mpm_halo(case, n)
    comp = n**3 * case.materials_per_cell() * c_mat
    comp += n**3 * PARTICLES_PER_CELL * case.solid * c_p * (1 + extra)
    b = 8 * (f_ice + f_mpm)
    msgs = m_ice + m_mpm
    comm = (r_ice + r_mpm) * alpha + msgs * O_MSG + b / bw + 2 * b / PACK
    comm += allreduce(p, alpha)
    return comp, comm, b, msgs


def weak_efficiency(case, n, p, c_mat, c_p, **net):
    comp, comm, _, _ = step_time(case, n, p, c_mat, c_p, **net)
    return pure_compute(case, n, c_mat, c_p) / (comp + comm)


def strong_point(case, big_n, p, c_mat, c_p, **net):
    """(block edge n, step s, communication share, E) of N^3 cells on p ranks."""
    n = big_n / p ** (1 / 3)
    comp, comm, _, _ = step_time(case, n, p, c_mat, c_p, **net)
    t1 = pure_compute(case, big_n, c_mat, c_p)
    return n, comp + comm, comm / (comp + comm), t1 / (p * (comp + comm))


# ----------------------------------------------------------------------------------------
# the cylinder: particles per cell from the seeding rule, cuts, load-balance efficiency
# ----------------------------------------------------------------------------------------
def in_annulus(x, y, radii):
    r = math.hypot(x, y)
    return radii[0] <= r < radii[1]


def box_in_annulus(lo, hi, radii):
    """True / False if the box lies inside / outside the annulus, None if a circle cuts it."""
    near = math.hypot(max(lo[0], 0.0), max(lo[1], 0.0))  # the box lies in x, y >= 0
    far = math.hypot(hi[0], hi[1])
    if far <= radii[0] or near >= radii[1]:
        return False
    if near >= radii[0] and far <= radii[1]:
        return True
    return None


def sub_cell_has_particle(cx, cy, h, radii):
    """The clipped fill rule (systems/src/seeding.rs): a sub-cell of centre (cx, cy) and
    half-size h holds a particle if it lies inside (uncut) or any of its CYL_SAMPLES^2
    samples does (cut)."""
    whole = box_in_annulus((cx - h, cy - h), (cx + h, cy + h), radii)
    if whole is not None:
        return whole
    m = CYL_SAMPLES
    for a in range(m):
        y = cy - h + (a + 0.5) / m * 2 * h
        for b in range(m):
            if in_annulus(cx - h + (b + 0.5) / m * 2 * h, y, radii):
                return True
    return False


def cylinder_particles(res, radii=CYL_RADII):
    """Particles per cell [j][i] of the cylinder's steel at `res` cells per axis (a particle
    sits inside its sub-cell, so in the sub-cell's cell)."""
    dx = CYL_EXTENT / res
    sub = dx / CYL_PPC
    counts = [[0] * res for _ in range(res)]
    for j in range(res):
        for i in range(res):
            lo, hi = (i * dx, j * dx), ((i + 1) * dx, (j + 1) * dx)
            whole = box_in_annulus(lo, hi, radii)
            if whole is not None:
                counts[j][i] = CYL_PPC**2 if whole else 0
                continue
            for sj in range(CYL_PPC):
                for si in range(CYL_PPC):
                    cx, cy = lo[0] + (si + 0.5) * sub, lo[1] + (sj + 0.5) * sub
                    counts[j][i] += sub_cell_has_particle(cx, cy, 0.5 * sub, radii)
    return counts


def cell_costs(particles, c_cell, c_part):
    """cost(i, j) = c_cell + n_p(i, j) c_part"""
    return [[c_cell + n * c_part for n in row] for row in particles]


class Loads:
    """Summed-area table of a 2D cost field: the load of any block in O(1)."""

    def __init__(self, costs):
        self.ny, self.nx = len(costs), len(costs[0])
        self.s = [[0.0] * (self.nx + 1) for _ in range(self.ny + 1)]
        for j, row in enumerate(costs):
            acc = 0.0
            for i, c in enumerate(row):
                acc += c
                self.s[j + 1][i + 1] = self.s[j][i + 1] + acc

    def block(self, x0, x1, y0, y1):
        s = self.s
        return s[y1][x1] - s[y0][x1] - s[y1][x0] + s[y0][x0]

    def total(self):
        return self.block(0, self.nx, 0, self.ny)

    def column_profile(self):
        return [self.block(i, i + 1, 0, self.ny) for i in range(self.nx)]

    def row_profile(self, x0=0, x1=None):
        x1 = self.nx if x1 is None else x1
        return [self.block(x0, x1, j, j + 1) for j in range(self.ny)]


def granule_bounds(cells, granule):
    """Admissible cut positions: multiples of `granule`, and the end."""
    b = list(range(0, cells, granule)) + [cells]
    return b


def uniform_cuts(cells, parts, granule):
    """Cuts at k cells/parts, rounded to the nearest multiple of `granule`."""
    return [min(cells, granule * round(k * cells / parts / granule)) for k in range(1, parts)]


def prefix_cuts(profile, parts, granule):
    """Cuts where the prefix sum of `profile` is nearest to k/parts of its total, on
    multiples of `granule` (the design's stage 4)."""
    prefix = [0.0]
    for w in profile:
        prefix.append(prefix[-1] + w)
    cuts, last = [], 0
    for k in range(1, parts):
        goal = k * prefix[-1] / parts
        cands = [c for c in granule_bounds(len(profile), granule) if c >= last]
        last = min(cands, key=lambda c: abs(prefix[c] - goal))
        cuts.append(last)
    return cuts


def bottleneck_cuts(slab_load, cells, parts, granule):
    """Cuts of one axis into `parts` minimising the largest block load, the other axis's
    cuts fixed; slab_load(a, b) gives the loads of the blocks of the slab [a, b).  Greedy
    probe of a bottleneck B (optimal for fixed other cuts) inside a bisection on B."""
    bounds = granule_bounds(cells, granule)

    def probe(limit):
        cuts, start = [], 0
        for k in range(1, len(bounds)):
            if max(slab_load(start, bounds[k])) > limit:
                if bounds[k - 1] == start:
                    return None  # one granule alone exceeds the limit
                cuts.append(bounds[k - 1])
                start = bounds[k - 1]
                if max(slab_load(start, bounds[k])) > limit:
                    return None
        return cuts if len(cuts) <= parts - 1 else None

    lo, hi = 0.0, max(slab_load(0, cells))
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if probe(mid) is None:
            lo = mid
        else:
            hi = mid
    cuts = probe(hi)
    return cuts + [cells] * (parts - 1 - len(cuts))


def rectilinear_efficiency(loads, xcuts, ycuts):
    """E = mean rank load / max rank load (compute only) of a px x py rank grid."""
    xs, ys = [0] + xcuts + [loads.nx], [0] + ycuts + [loads.ny]
    blocks = [loads.block(xs[a], xs[a + 1], ys[b], ys[b + 1])
              for a in range(len(xs) - 1) for b in range(len(ys) - 1)]
    return loads.total() / (len(blocks) * max(blocks))


def refined_cuts(loads, px, py, granule, rounds=8):
    """Rectilinear cuts refined from the prefix-sum and the uniform cuts by alternating
    bottleneck passes over x and y (Nicol's iteration); the best pair seen."""
    starts = [(prefix_cuts(loads.column_profile(), px, granule),
               prefix_cuts(loads.row_profile(), py, granule)),
              (uniform_cuts(loads.nx, px, granule), uniform_cuts(loads.ny, py, granule))]
    best = max((rectilinear_efficiency(loads, xc, yc), xc, yc) for xc, yc in starts)
    for xc, yc in starts:
        best = max(best, refine_from(loads, xc, yc, px, py, granule, rounds))
    return best[1], best[2]


def refine_from(loads, xc, yc, px, py, granule, rounds):
    best = (rectilinear_efficiency(loads, xc, yc), xc, yc)
    for _ in range(rounds):
        ys = [0] + yc + [loads.ny]
        xc = bottleneck_cuts(
            lambda a, b: [loads.block(a, b, ys[k], ys[k + 1]) for k in range(py)],
            loads.nx, px, granule)
        xs = [0] + xc + [loads.nx]
        yc = bottleneck_cuts(
            lambda a, b: [loads.block(xs[k], xs[k + 1], a, b) for k in range(px)],
            loads.ny, py, granule)
        best = max(best, (rectilinear_efficiency(loads, xc, yc), xc, yc))
    return best


def jagged_efficiency(loads, px, py, granule):
    """x slabs by prefix sums, then each slab cut along y by its own prefix sums: blocks
    stay boxes, but a rank face meets several neighbours (not a Cartesian rank grid)."""
    xs = [0] + prefix_cuts(loads.column_profile(), px, granule) + [loads.nx]
    blocks = []
    for a in range(px):
        ys = [0] + prefix_cuts(loads.row_profile(xs[a], xs[a + 1]), py, granule) + [loads.ny]
        blocks += [loads.block(xs[a], xs[a + 1], ys[b], ys[b + 1]) for b in range(py)]
    return loads.total() / (len(blocks) * max(blocks))


def hilbert_order(side):
    """(x, y) of a side x side grid (side a power of 2) in Hilbert-curve order."""
    cells = []
    for d in range(side * side):
        x = y = 0
        t, q = d, 1
        while q < side:
            rx = 1 & (t // 2)
            ry = 1 & (t ^ rx)
            if ry == 0:  # rotate the quadrant
                if rx == 1:
                    x, y = q - 1 - x, q - 1 - y
                x, y = y, x
            x, y = x + q * rx, y + q * ry
            t //= 4
            q *= 2
        cells.append((x, y))
    return cells


def curve_efficiency(loads, ranks, granule):
    """Granules (granule^2 cells) along a Hilbert curve, cut into `ranks` contiguous
    chunks of least bottleneck (Uintah's patches along a space-filling curve): rank blocks
    are unions of granules, with irregular neighbours."""
    tiles = -(-loads.nx // granule)
    side = 1 << max(0, (tiles - 1).bit_length())
    seq = []
    for x, y in hilbert_order(side):
        if x < tiles and y < tiles:
            x0, y0 = x * granule, y * granule
            seq.append(loads.block(x0, min(x0 + granule, loads.nx),
                                   y0, min(y0 + granule, loads.ny)))
    prefix = [0.0]
    for w in seq:
        prefix.append(prefix[-1] + w)

    def chunks_within(limit):
        """Greedy count of chunks of load <= limit (None if one granule exceeds it)."""
        count, start = 0, 0
        while start < len(seq):
            if seq[start] > limit:
                return None
            end = bisect.bisect_right(prefix, prefix[start] + limit) - 1
            count, start = count + 1, end
        return count

    lo, hi = max(seq), prefix[-1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        c = chunks_within(mid)
        if c is not None and c <= ranks:
            hi = mid
        else:
            lo = mid
    return prefix[-1] / (ranks * hi)


def partition_efficiency(method, loads, weights, res, px, py, granule):
    """Load-balance efficiency of `method`; cuts from `weights`, loads from `loads`."""
    if method == "uniform":
        return rectilinear_efficiency(loads, uniform_cuts(res, px, granule),
                                      uniform_cuts(res, py, granule))
    if method == "prefix":
        return rectilinear_efficiency(loads, prefix_cuts(weights.column_profile(), px, granule),
                                      prefix_cuts(weights.row_profile(), py, granule))
    if method == "refined":
        return rectilinear_efficiency(loads, *refined_cuts(loads, px, py, granule))
    if method == "curve":
        return curve_efficiency(loads, px * py, granule)
    return jagged_efficiency(loads, px, py, granule)


# ----------------------------------------------------------------------------------------
# reports
# ----------------------------------------------------------------------------------------
def fmt_rate(v):
    return f"{v / 1e6:.2f}"


def print_rates(rates):
    print("## Measured per-core rates (mpmice bench --threads 1)\n")
    print("| quantity | run (`mpmice bench ... --threads 1`) | median M/s | range M/s "
          "| per step used |")
    print("|---|---|---:|---:|---|")
    for key, run in BENCH_RUNS.items():
        med, lo, hi = rates[key]
        if key.startswith("ice"):
            used = f"{1e9 / (med * ICE_BENCH_MATERIALS):.0f} ns / material-cell"
        else:
            used = f"{1e9 / med:.0f} ns / particle"
        print(f"| {key} | `{run}` | {fmt_rate(med)} | {fmt_rate(lo)}–{fmt_rate(hi)} "
              f"| {used} |")
    print()


def weak_cases():
    return [
        Case("ICE 2 fluids, 2nd order", fluids=2),
        Case("MPM linear, 8 ppc, D2", solids=1, solid=1.0),
        Case("MPM linear, 8 ppc, D1 ghost particles", solids=1, solid=1.0, mpm="D1"),
        Case("MPM uGIMP, 8 ppc, D2", solids=1, solid=1.0, shape="gimp"),
        Case("MPM uGIMP, 8 ppc, D1 ghost particles", solids=1, solid=1.0, shape="gimp",
             mpm="D1"),
        Case("MPMICE 2 fluids + 1 solid (25 % of cells, uGIMP), D2, balanced", fluids=2,
             solids=1, solid=0.25, shape="gimp"),
    ]


def costs_for(case, rates, dim=3, which=0):
    pick = {k: (v[which],) for k, v in rates.items()}
    return cost_per_material_cell(pick, dim), cost_per_particle(pick, dim, case.shape)


def print_weak(rates):
    print("## Weak scaling (n^3 cells per rank, 3D rates; E flat in P to two digits)\n")
    print("| case | n | halo MB/step | messages | compute ms | comm ms | "
          + " | ".join(f"E at {p:.0e}".replace("e+0", "e") for p in RANKS) + " |")
    print("|---|---:|---:|---:|---:|---:|" + "---:|" * len(RANKS))
    for case in weak_cases():
        c_mat, c_p = costs_for(case, rates)
        for n in WEAK_BLOCKS:
            comp, comm, b, msgs = step_time(case, n, 1000, c_mat, c_p)
            es = [weak_efficiency(case, n, p, c_mat, c_p) for p in RANKS]
            print(f"| {case.name} | {n} | {b / 1e6:.2f} | {msgs} | {1e3 * comp:.1f} | "
                  f"{1e3 * comm:.2f} | " + " | ".join(f"{e:.2f}" for e in es) + " |")
    print()


def strong_cases():
    return [
        ("ICE 1024^3, 2 fluids", 1024, Case("", fluids=2)),
        ("ICE 512^3, 2 fluids", 512, Case("", fluids=2)),
        ("MPM linear 512^3 cells x 8 ppc, D2", 512, Case("", solids=1, solid=1.0)),
        ("MPM linear 512^3 cells x 8 ppc, D1", 512, Case("", solids=1, solid=1.0, mpm="D1")),
        ("MPM uGIMP 512^3 cells x 8 ppc, D2", 512,
         Case("", solids=1, solid=1.0, shape="gimp")),
        ("MPMICE 1024^3, solid in 25 %, D2, balanced", 1024,
         Case("", fluids=2, solids=1, solid=0.25, shape="gimp")),
    ]


def print_strong(rates):
    print("## Strong scaling (fixed global N^3, 1 rank per core, E = T_1 / (P T_P))\n")
    print("| problem | " + " | ".join(f"P = {p}" for p in RANKS) + " |")
    print("|---|" + "---|" * len(RANKS))
    for name, big_n, case in strong_cases():
        c_mat, c_p = costs_for(case, rates)
        cells = []
        for p in RANKS:
            n, t, share, e = strong_point(case, big_n, p, c_mat, c_p)
            step = f"{t:.3g} s" if t >= 1 else f"{1e3 * t:.3g} ms"
            cells.append(f"n = {n:.0f}, {step}, comm {100 * share:.0f} %, **E {e:.2f}**")
        print(f"| {name} | " + " | ".join(cells) + " |")
    print()


def print_sensitivity(rates):
    print("## Sensitivity (weak, n = 64, P = 10^4)\n")
    net = dict(SENSITIVITY_NET)
    print("| case | base | HDR100: 0.75 GB/s, alpha 2 us | fastest measured run "
          "| 2D median rates | HDR100 + fastest run |")
    print("|---|---:|---:|---:|---:|---:|")
    for case in weak_cases():
        c_mat, c_p = costs_for(case, rates)
        f_mat, f_p = costs_for(case, rates, which=2)
        d_mat, d_p = costs_for(case, rates, dim=2)
        row = [
            weak_efficiency(case, 64, 10000, c_mat, c_p),
            weak_efficiency(case, 64, 10000, c_mat, c_p, **net),
            weak_efficiency(case, 64, 10000, f_mat, f_p),
            weak_efficiency(case, 64, 10000, d_mat, d_p),
            weak_efficiency(case, 64, 10000, f_mat, f_p, **net),
        ]
        print(f"| {case.name} | " + " | ".join(f"{e:.2f}" for e in row) + " |")
    print()


def cylinder_particle_count(res, outer_radius):
    return sum(map(sum, cylinder_particles(res, (CYL_RADII[0], outer_radius))))


def callgrind_cell_and_particle():
    """(a, b) instructions per cell and per particle and step from the two callgrind runs:
    I = N_cells a + N_p b at the same cells and two particle counts."""
    res, (s0, s1) = CYL_CALLGRIND["resolution"], CYL_CALLGRIND["steps"]
    radii = [r for r in CYL_CALLGRIND if isinstance(r, float)]
    per_step = {r: (CYL_CALLGRIND[r][1] - CYL_CALLGRIND[r][0]) / (s1 - s0) for r in radii}
    n_p = {r: cylinder_particle_count(res, r) for r in radii}
    hi, lo = max(radii), min(radii)
    b = (per_step[hi] - per_step[lo]) / (n_p[hi] - n_p[lo])
    a = (per_step[lo] - n_p[lo] * b) / res**2
    return a, b, per_step, n_p


def cylinder_weights(rates):
    """(label, unit, c_cell, c_part): from the benchmark rates (ICE materials x c_mat +
    n_p x c_uGIMP, 2D medians), and the cylinder's own callgrind regression."""
    c_mat = cost_per_material_cell(rates, 2)
    a, b, _, _ = callgrind_cell_and_particle()
    return [("benchmark rates", "ns", CYL_MATERIALS * c_mat * 1e9,
             cost_per_particle(rates, 2, "gimp") * 1e9),
            ("the cylinder's callgrind regression", "instructions", a, b)]


def print_cylinder(rates):
    print("## Load balance of the pressurized cylinder (2D, compute only)\n")
    weights = cylinder_weights(rates)
    print("| cost weights | c_cell (per cell and step) | c_part (per particle and step) "
          "| c_part / c_cell |")
    print("|---|---:|---:|---:|")
    for label, unit, c_cell, c_part in weights:
        print(f"| {label} | {c_cell:.0f} {unit} | {c_part:.0f} {unit} "
              f"| {c_part / c_cell:.3f} |")
    a, b, per_step, n_p = callgrind_cell_and_particle()
    print("\n(callgrind at " + ", ".join(
        f"r_o = {r}: {n_p[r]} particles, {per_step[r] / 1e6:.2f} M instructions per step"
        for r in sorted(per_step, reverse=True)) + ")\n")
    print("| cells | particles | cells with particles | 1-core step, benchmark weights "
          "| measured 1-core step (median, range) | measured particle share |")
    print("|---:|---:|---:|---:|---:|---:|")
    fields = {}
    _, _, c_cell, c_part = weights[0]
    for res in CYL_RESOLUTIONS:
        particles = cylinder_particles(res)
        fields[res] = particles
        total_p = sum(map(sum, particles))
        filled = sum(1 for row in particles for v in row if v)
        model = (res * res * c_cell + total_p * c_part) * 1e-9
        med, lo, hi = CYL_MEASURED_STEP.get(res, (None, None, None))
        meas = f"{1e3 * med:.2f} ms ({1e3 * lo:.2f}–{1e3 * hi:.2f})" if med else "—"
        share = CYL_MEASURED_PARTICLE_SHARE.get(res)
        print(f"| {res}^2 | {total_p} | {filled} ({100 * filled / res**2:.0f} %) "
              f"| {1e3 * model:.2f} ms | {meas} | {share if share else '—'} |")
    print()
    methods = [  # (name in the tables, what it is, partition, cut by Uintah's weights)
        ("uniform", "uniform blocks", "uniform", False),
        ("prefix", "per-axis prefix sums of the cost weights (the design's stage 4)",
         "prefix", False),
        ("prefix-Uintah", "per-axis prefix sums of Uintah's weights 1 + 1.25 n_p", "prefix",
         True),
        ("refined", "rectilinear cuts refined by alternating bottleneck passes over x and y",
         "refined", False),
        ("jagged", "x slabs by prefix sums, each cut along y by its own (not a Cartesian "
         "rank grid)", "jagged", False),
        ("Hilbert", "granules along a Hilbert curve in contiguous chunks of least "
         "bottleneck (not a Cartesian rank grid)", "curve", False),
    ]
    for short, long, _, _ in methods:
        print(f"* **{short}**: {long}")
    print()
    verdict = []
    grids = " | ".join(f"{res}^2, {px * py}" for res in CYL_RESOLUTIONS
                       for px, py in CYL_RANK_GRIDS)
    for label, _, c_cell, c_part in weights:
        print(f"Efficiency E = mean / max rank load, loads from {label} "
              f"(columns: cells, ranks in a square rank grid):\n")
        print(f"| cuts | on multiples of | {grids} |")
        print("|---|---:|" + "---:|" * (len(CYL_RESOLUTIONS) * len(CYL_RANK_GRIDS)))
        loads = {r: Loads(cell_costs(fields[r], c_cell, c_part)) for r in CYL_RESOLUTIONS}
        uintah = {r: Loads(cell_costs(fields[r], *UINTAH_WEIGHTS)) for r in CYL_RESOLUTIONS}
        for name, _, method, by_uintah in methods:
            for g in CYL_GRANULES:
                es = []
                for res in CYL_RESOLUTIONS:
                    w = uintah[res] if by_uintah else loads[res]
                    for px, py in CYL_RANK_GRIDS:
                        e = partition_efficiency(method, loads[res], w, res, px, py, g)
                        es.append(e)
                        if px * py == LB_TARGET[0]:
                            verdict.append((label, res, name, method, g, e))
                print(f"| {name} | {g} | " + " | ".join(f"{e:.2f}" for e in es) + " |")
        print()
    ranks, target = LB_TARGET
    print(f"At {ranks} ranks, against the target E >= {target}:\n")
    print("| loads from | cells | on multiples of | best rectilinear rank grid "
          "| best other | E >= target by |")
    print("|---|---:|---:|---|---|---|")
    cartesian = {"uniform", "prefix", "refined"}
    for label, _, _, _ in weights:
        for res in CYL_RESOLUTIONS:
            for g in CYL_GRANULES:
                rows = [(e, name, method) for lab, r, name, method, gg, e in verdict
                        if lab == label and r == res and gg == g]
                rect = max((e, n) for e, n, m in rows if m in cartesian)
                other = max((e, n) for e, n, m in rows if m not in cartesian)
                ok = [n for e, n, _ in rows if e >= target]
                print(f"| {label} | {res}^2 | {g} | {rect[0]:.3f} ({rect[1]}) "
                      f"| {other[0]:.3f} ({other[1]}) | {', '.join(ok) if ok else 'none'} |")
    print()


# ----------------------------------------------------------------------------------------
# inputs from the command line
# ----------------------------------------------------------------------------------------
def rates_from_bench(path):
    """(median, min, max) per rate from a file of bench records, one JSON object a line:
    {"cmd": "mpmice bench <run> --threads 1", "result": <the bench JSON>}."""
    runs = {key: [] for key in BENCH_RUNS}
    shares = {"linear": [], "gimp": []}
    cylinder = {}
    try:
        f = open(path, encoding="utf-8")
    except OSError as err:
        raise SystemExit(f"--bench {path}: {err.strerror}")
    with f:
        for line_no, line in enumerate(f, 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
                cmd, res = rec["cmd"], rec["result"]
            except (ValueError, KeyError) as err:
                raise SystemExit(f"{path}:{line_no}: not a bench record ({err})")
            if res.get("threads") != 1:
                raise SystemExit(f"{path}:{line_no}: a rate must come from --threads 1")
            if res["scenario"] == "cylinder":
                share = sum(res["step_share"].get(k, 0.0) for k in PARTICLE_SETS)
                cylinder.setdefault(res["resolution"], []).append(
                    (1.0 / res["steps_per_second"], share))
                continue
            key = next((k for k, run in BENCH_RUNS.items() if f"bench {run} " in cmd + " "),
                       None)
            if key is None:
                raise SystemExit(f"{path}:{line_no}: unknown run `{cmd}`")
            rate = res["cell_steps_per_second"] if key.startswith("ice") else \
                res["particle_steps_per_second"]
            runs[key].append(rate)
            if key.endswith("3d") and key.startswith("mpm"):
                shares[key.split("_")[1]].append(res["step_share"]["1 particles to grid"])
    missing = [k for k, v in runs.items() if not v]
    if missing:
        raise SystemExit(f"{path}: no runs for {', '.join(missing)}")
    rates = {k: (statistics.median(v), min(v), max(v)) for k, v in runs.items()}
    for shape, v in shares.items():
        P2G_SHARE[shape] = round(statistics.median(v), 3)
    for res, v in cylinder.items():
        steps = [t for t, _ in v]
        CYL_MEASURED_STEP[res] = (statistics.median(steps), min(steps), max(steps))
        CYL_MEASURED_PARTICLE_SHARE[res] = round(statistics.median(sh for _, sh in v), 3)
    counts = {k: len(v) for k, v in runs.items()}
    print(f"(rates from {path}: runs per rate {counts}; P2G share "
          + ", ".join(f"{k} {v:.2f}" for k, v in P2G_SHARE.items()) + ")\n")
    return rates


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bench", metavar="FILE",
                    help="derive the rates (median, range) from bench records instead of "
                         "the defaults above")
    ap.add_argument("--rate", action="append", default=[], metavar="KEY=PER_SECOND",
                    help=f"override a median rate; keys: {', '.join(RATES)}")
    return ap.parse_args(argv)


def main(argv):
    args = parse_args(argv)
    rates = rates_from_bench(args.bench) if args.bench else dict(RATES)
    for item in args.rate:
        key, _, value = item.partition("=")
        try:
            v = float(value)
        except ValueError:
            raise SystemExit(f"--rate {item}: not a number")
        if key not in rates or not v > 0:
            raise SystemExit(f"--rate {item}: key must be one of {', '.join(rates)}, "
                             "value > 0")
        rates[key] = (v, v, v)
    print_rates(rates)
    print_weak(rates)
    print_strong(rates)
    print_sensitivity(rates)
    print_cylinder(rates)


if __name__ == "__main__":
    main(sys.argv[1:])

//! The RVE pool spread over MPI ranks (`--features mpi`, `mpirun -n P multifrac run ...`).
//!
//! Every rank keeps an in-process [`RvePool`] of the points it owns, so each RVE computes
//! exactly as in a single-process run; only ε̄ goes out and σ̄, σ_zz, C* and error flags come
//! back. Rank 0 owns the global model and the outputs, keeps a mirror of every point's
//! [`PointInfo`] from the committed responses the ranks return, and holds the owner table.
//! Points start round-robin (point `i` on rank `i % P`); every few commits rank 0 reassigns them
//! by the factorizations each did since the last check (longest processing time first, [`lpt`])
//! and moves a point by its saved state ([`PointState`]), which carries everything the next
//! solve depends on, so results stay bit-identical. The other ranks serve commands until rank 0
//! sends Stop, which it does on every exit path (the [`Link`] drop), after collecting every
//! reply still owed, so no rank is left blocked.
use crate::run_config::{build_run_with, PoolSpec};
use anyhow::Result;
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::Threading;
use multifrac::codec::{ByteReader, ByteWriter};
use multifrac::homogenize::{RveDefinition, TangentMethod};
use multifrac::material::BulkResponse;
use multifrac::model::PointPool;
use multifrac::model::SolveCounts;
use multifrac::multiscale::{LinkedPoint, LinkedPool, PointInfo, PointState, RveCost, RvePool};
use multifrac::solver::{NewtonSettings, PoolError};
use multifrac::voigt::{Strain, Stress, Tangent};
use std::cell::RefCell;
use std::path::Path;
use std::process::ExitCode;
use std::rc::Rc;
use std::sync::Arc;
use std::time::Duration;

const EVALUATE: u64 = 1;
const COMMIT: u64 = 2;
const REVERT: u64 = 3;
const MARK_LOCALIZED: u64 = 4;
const WRITE_VTU: u64 = 5;
const SAVE: u64 = 6;
const RESTORE: u64 = 7;
const STOP: u64 = 8;
/// Give up the listed points: reply with their states and drop them.
const EXTRACT: u64 = 9;
/// Take over the listed points from their states.
const ADOPT: u64 = 10;

const OK: u64 = 0;
const FAILED: u64 = 1;

/// Environment variable of rank 0: check the balance every N commits (0: never move a point).
pub const REBALANCE_ENV: &str = "MULTIFRAC_REBALANCE_EVERY";
/// Check interval without [`REBALANCE_ENV`]: every commit. On the main job (docs/cluster.md)
/// the last commit's counts predicted the next rounds better than five commits' did (the
/// softening points change from step to step), and a check costs nothing next to the solves.
const DEFAULT_REBALANCE_EVERY: usize = 1;
/// Points move only if the busiest rank did more than this times the mean work over the window
/// (and the new assignment would have done better): below it a move gains less than it risks
/// from the window not predicting the next steps.
const IMBALANCE_THRESHOLD: f64 = 1.05;

/// The check interval from [`REBALANCE_ENV`] (unset: the default); a bad value is an error
/// naming the variable.
fn rebalance_every() -> Result<usize, String> {
    match std::env::var(REBALANCE_ENV) {
        Err(std::env::VarError::NotPresent) => Ok(DEFAULT_REBALANCE_EVERY),
        Ok(v) => v.trim().parse().map_err(|_| format!("{REBALANCE_ENV}={v:?}: expected a whole number of commits (0: never rebalance)")),
        Err(e) => Err(format!("{REBALANCE_ENV}: {e}")),
    }
}

/// The initial owner table: point `i` on rank `i % size` (a damaging band spread along the
/// point order is shared by all ranks, rank 0 included).
fn round_robin(n: usize, size: usize) -> Vec<usize> {
    (0..n).map(|i| i % size).collect()
}

/// Each rank's points in ascending order (the order of its pool) from an owner table.
fn members(owners: &[usize], size: usize) -> Vec<Vec<usize>> {
    let mut m = vec![Vec::new(); size];
    owners.iter().enumerate().for_each(|(i, &r)| m[r].push(i));
    m
}

/// Longest processing time first: the free points by decreasing cost (equal costs: lower index
/// first) each go to the rank with the least load so far; among equally loaded ranks the
/// point's current owner if it is one of them (no needless moves), else the lowest rank. Pinned
/// points (localized ones, which cost nothing more) keep their owner. Deterministic, so every
/// run with the same counts makes the same moves.
fn lpt(costs: &[u64], current: &[usize], pinned: &[bool], ranks: usize) -> Vec<usize> {
    let mut load = vec![0u64; ranks];
    let mut owners = current.to_vec();
    let mut free = Vec::new();
    for (i, &r) in current.iter().enumerate() {
        if pinned[i] {
            load[r] += costs[i];
        } else {
            free.push(i);
        }
    }
    free.sort_by(|&a, &b| costs[b].cmp(&costs[a]).then(a.cmp(&b)));
    for i in free {
        let least = load.iter().copied().min().unwrap_or(0);
        let r = if load[current[i]] == least { current[i] } else { load.iter().position(|&l| l == least).unwrap_or(0) };
        owners[i] = r;
        load[r] += costs[i];
    }
    owners
}

/// Summed cost of each rank's points.
fn loads(costs: &[u64], owners: &[usize], ranks: usize) -> Vec<u64> {
    let mut load = vec![0u64; ranks];
    costs.iter().zip(owners).for_each(|(c, &r)| load[r] += c);
    load
}

/// Solve, tangent and failed time of a cost: what one thread spent.
fn thread_seconds(c: &RveCost) -> f64 {
    (c.solve + c.tangent + c.failed).as_secs_f64()
}

/// Largest over mean load (1 when all loads are zero).
fn imbalance(load: &[f64]) -> f64 {
    let mean = load.iter().sum::<f64>() / load.len().max(1) as f64;
    if mean > 0.0 {
        load.iter().copied().fold(0.0, f64::max) / mean
    } else {
        1.0
    }
}

/// Whether moving from loads `old` to `new` is worth it (see [`IMBALANCE_THRESHOLD`]).
fn worth_moving(old: &[u64], new: &[u64]) -> bool {
    let f = |l: &[u64]| l.iter().map(|&v| v as f64).collect::<Vec<_>>();
    imbalance(&f(old)) > IMBALANCE_THRESHOLD && new.iter().max() < old.iter().max()
}

/// An outgoing message: a command or status tag followed by its payload.
#[derive(Default)]
struct Writer(ByteWriter);

impl Writer {
    fn new(tag: u64) -> Writer {
        let mut w = Writer::default();
        w.0.u64(tag);
        w
    }
    fn bytes(&self) -> &[u8] {
        &self.0 .0
    }
    /// A list of point indices or counts.
    fn usizes(&mut self, v: impl ExactSizeIterator<Item = usize>) {
        self.0.u64s(v.map(|i| i as u64));
    }
    /// A pool's cumulative RVE cost: times in seconds, then the counts.
    fn cost(&mut self, c: &RveCost) {
        for t in [c.solve, c.tangent, c.failed] {
            self.0.f64(t.as_secs_f64());
        }
        for n in [c.evaluations, c.counts.newton_iterations, c.counts.factorizations] {
            self.0.u64(n as u64);
        }
    }
}

impl std::ops::Deref for Writer {
    type Target = ByteWriter;
    fn deref(&self) -> &ByteWriter {
        &self.0
    }
}

impl std::ops::DerefMut for Writer {
    fn deref_mut(&mut self) -> &mut ByteWriter {
        &mut self.0
    }
}

/// An incoming message; a short or malformed one is an error naming the sending rank.
struct Reader {
    bytes: ByteReader<Vec<u8>>,
    from: usize,
}

impl Reader {
    fn new(buf: Vec<u8>, from: usize) -> Reader {
        Reader { bytes: ByteReader::new(buf, 0), from }
    }
    fn read<T>(&mut self, what: &str, f: impl FnOnce(&mut ByteReader<Vec<u8>>) -> Option<T>) -> Result<T, String> {
        let len = self.bytes.input_len();
        f(&mut self.bytes).ok_or_else(|| format!("MPI rank {}: truncated or malformed message ({len} bytes) where {what} was expected", self.from))
    }
    fn u64(&mut self) -> Result<u64, String> {
        self.read("an integer", |r| r.u64())
    }
    fn f64(&mut self) -> Result<f64, String> {
        self.read("a number", |r| r.f64())
    }
    fn usize(&mut self) -> Result<usize, String> {
        self.read("a count", |r| r.count())
    }
    fn str(&mut self) -> Result<String, String> {
        self.read("a text", |r| r.string())
    }
    fn strain(&mut self) -> Result<Strain, String> {
        self.read("a strain", |r| r.strain())
    }
    fn tangent(&mut self) -> Result<Tangent, String> {
        self.read("a tangent", |r| r.tangent())
    }
    fn response(&mut self) -> Result<BulkResponse, String> {
        self.read("a response", |r| r.response())
    }
    fn cost(&mut self) -> Result<RveCost, String> {
        let mut secs = [Duration::ZERO; 3];
        for t in &mut secs {
            *t = Duration::try_from_secs_f64(self.f64()?).map_err(|e| format!("MPI rank {}: RVE cost time: {e}", self.from))?;
        }
        // Counts, not lengths of what follows: read as plain integers.
        let mut n = || self.u64().and_then(|v| usize::try_from(v).map_err(|e| format!("RVE cost count: {e}")));
        let (evaluations, newton_iterations, factorizations) = (n()?, n()?, n()?);
        Ok(RveCost { solve: secs[0], tangent: secs[1], failed: secs[2], evaluations, counts: SolveCounts { newton_iterations, factorizations } })
    }
    fn state(&mut self) -> Result<PointState, String> {
        self.read("a point state", |r| r.point_state())
    }
    /// A list of point indices or counts.
    fn usizes(&mut self) -> Result<Vec<usize>, String> {
        let v = self.read("a list of integers", |r| r.u64s())?;
        v.into_iter().map(|i| usize::try_from(i).map_err(|e| format!("MPI rank {}: {e}", self.from))).collect()
    }
    /// One point index.
    fn index(&mut self) -> Result<usize, String> {
        let i = self.u64()?;
        usize::try_from(i).map_err(|e| format!("MPI rank {}: point index: {e}", self.from))
    }
    /// Reads the OK/FAILED word of a reply; a failure carries its message.
    fn status(&mut self) -> Result<(), String> {
        match self.u64()? {
            OK => Ok(()),
            _ => Err(self.str()?),
        }
    }
}

/// Rank 0's channel to the other ranks. It counts the replies each rank still owes; dropping
/// it collects them and sends Stop, so the workers end on every exit path of rank 0.
pub struct Link {
    world: SimpleCommunicator,
    size: usize,
    owed: RefCell<Vec<usize>>,
}

impl Link {
    fn send(&self, rank: usize, msg: Writer, reply: bool) {
        self.world.process_at_rank(rank as i32).send(msg.bytes());
        if reply {
            self.owed.borrow_mut()[rank] += 1;
        }
    }

    fn receive(&self, rank: usize) -> Reader {
        let (buf, _) = self.world.process_at_rank(rank as i32).receive_vec::<u8>();
        let mut owed = self.owed.borrow_mut();
        owed[rank] = owed[rank].saturating_sub(1);
        Reader::new(buf, rank)
    }

    /// Ranks 1..P.
    fn workers(&self) -> std::ops::Range<usize> {
        1..self.size
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        for r in self.workers() {
            while self.owed.borrow()[r] > 0 {
                self.receive(r);
            }
            self.send(r, Writer::new(STOP), false);
        }
    }
}

/// The MPI job, when the binary was started by `mpirun` with more than one rank.
pub struct Cluster {
    /// Rank 0 only. Declared first: dropped (Stop sent) before MPI is finalized.
    link: Option<Rc<Link>>,
    world: SimpleCommunicator,
    _universe: Universe,
}

impl Cluster {
    /// Joins the MPI job if the launcher says it has more than one rank (OpenMPI's
    /// `OMPI_COMM_WORLD_SIZE`, or `PMI_SIZE` of PMI launchers); a plain start never touches MPI.
    pub fn from_env() -> Option<Cluster> {
        let size = ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"].iter().find_map(|k| std::env::var(k).ok()?.parse::<usize>().ok())?;
        if size < 2 {
            return None;
        }
        // Only the main thread calls MPI; rayon threads never do.
        let (universe, _) = mpi::initialize_with_threading(Threading::Funneled)?;
        let world = universe.world();
        let size = world.size() as usize;
        if size < 2 {
            return None;
        }
        let link = (world.rank() == 0).then(|| Rc::new(Link { world: universe.world(), size, owed: RefCell::new((0..size).map(|r| usize::from(r > 0)).collect()) }));
        Some(Cluster { link, world, _universe: universe })
    }

    /// True on rank 0.
    pub fn is_root(&self) -> bool {
        self.link.is_some()
    }

    /// Rank 0's pool builder for [`build_run_with`].
    pub fn pool(&self, spec: PoolSpec) -> Result<Option<Box<dyn LinkedPool>>, String> {
        let link = self.link.clone().ok_or("only MPI rank 0 builds the distributed pool")?;
        Ok(Some(Box::new(MpiPool::new(link, spec)?)))
    }

    /// A worker rank's whole `run`: reads the same config, builds the RVEs of its first points,
    /// reports them to rank 0 and serves commands until Stop. Writes no outputs.
    pub fn serve(&self, config: &Path) -> Result<ExitCode> {
        let (rank, size) = (self.world.rank() as usize, self.world.size() as usize);
        let mut spec = None;
        let built = build_run_with(config, Path::new("."), false, |s| {
            spec = Some(s);
            Ok(None)
        });
        let local = match built {
            Ok(_) => spec.map(|s| Local::new(s, rank, size)).transpose(),
            Err(e) => Err(PoolError::Distributed(e.to_string())),
        };
        let mut ready = Writer::default();
        match &local {
            Ok(l) => {
                ready.u64(OK);
                let infos = l.as_ref().map(|l| l.pool.infos()).unwrap_or_default();
                ready.u64(infos.len() as u64);
                for i in &infos {
                    ready.tangent(&i.initial_tangent);
                    ready.response(&i.committed);
                }
            }
            Err(e) => {
                ready.u64(FAILED);
                ready.string(&e.to_string());
            }
        }
        let root = self.world.process_at_rank(0);
        root.send(ready.bytes());
        let mut local = local.ok().flatten();
        loop {
            let (buf, _) = root.receive_vec::<u8>();
            let mut cmd = Reader::new(buf, 0);
            let tag = cmd.u64().unwrap_or(STOP);
            if tag == STOP {
                return Ok(ExitCode::SUCCESS);
            }
            // Rank 0 sends nothing but Stop to a rank whose setup failed.
            let Some(l) = local.as_mut() else { continue };
            if let Some(reply) = serve_command(l, tag, &mut cmd) {
                root.send(reply.bytes());
            }
        }
    }
}

/// One rank's share of the points: its pool, which global point each of the pool's points is,
/// and what it needs to build the RVE of a point it takes over.
struct Local {
    pool: RvePool,
    /// Global index of each point of `pool`, ascending.
    global: Vec<usize>,
    links: Vec<(usize, u64, Arc<RveDefinition>)>,
    method: TangentMethod,
    newton: NewtonSettings,
}

impl Local {
    /// Builds the RVEs of `rank`'s round-robin share of `spec`'s points.
    fn new(spec: PoolSpec, rank: usize, size: usize) -> Result<Local, PoolError> {
        let global = members(&round_robin(spec.links.len(), size), size).swap_remove(rank);
        let mine = global.iter().map(|&i| spec.links[i].clone()).collect();
        let pool = RvePool::new(mine, spec.coupling, spec.method, spec.newton, spec.dt0)?.with_tangent_form(spec.form);
        Ok(Local { pool, global, links: spec.links, method: spec.method, newton: spec.newton })
    }

    /// Position of global point `i` in the pool.
    fn position(&self, i: usize) -> Result<usize, String> {
        self.global.binary_search(&i).map_err(|_| format!("linked point {i} is not on this rank"))
    }

    /// Takes the points `give` (ascending) out of the pool and returns their states, in order.
    fn extract(&mut self, give: &[usize]) -> Result<Vec<PointState>, String> {
        give.iter().try_for_each(|&i| self.position(i).map(|_| ()))?;
        let (mut keep, mut kept, mut states) = (Vec::new(), Vec::new(), Vec::new());
        for (p, i) in self.pool.replace_points(Vec::new()).into_iter().zip(std::mem::take(&mut self.global)) {
            if give.binary_search(&i).is_ok() {
                states.push(p.state());
            } else {
                keep.push(p);
                kept.push(i);
            }
        }
        self.pool.replace_points(keep);
        self.global = kept;
        Ok(states)
    }

    /// Takes over the points `incoming` (global index, virgin tangent, state; ascending), each
    /// on a fresh RVE of its definition, merged into the pool in global order.
    fn adopt(&mut self, incoming: Vec<(usize, Tangent, PointState)>) -> Result<(), String> {
        let mut new = Vec::with_capacity(incoming.len());
        for (i, tangent, state) in incoming {
            let (cell, label, def) = self.links.get(i).ok_or_else(|| format!("no linked point {i} ({} points)", self.links.len()))?;
            if self.global.binary_search(&i).is_ok() {
                return Err(format!("linked point {i} is already on this rank"));
            }
            new.push((i, LinkedPoint::from_state(*cell, *label, def, self.method, self.newton, tangent, &state).map_err(|e| e.to_string())?));
        }
        let old: Vec<(usize, LinkedPoint)> = std::mem::take(&mut self.global).into_iter().zip(self.pool.replace_points(Vec::new())).collect();
        let mut all: Vec<(usize, LinkedPoint)> = old.into_iter().chain(new).collect();
        all.sort_by_key(|(i, _)| *i);
        let (global, points): (Vec<usize>, Vec<LinkedPoint>) = all.into_iter().unzip();
        self.global = global;
        self.pool.replace_points(points);
        Ok(())
    }
}

/// Carries out one command on this rank's points; the reply, if the command has one.
fn serve_command(local: &mut Local, tag: u64, cmd: &mut Reader) -> Option<Writer> {
    let failed = |msg: String| {
        let mut w = Writer::default();
        w.u64(FAILED);
        w.string(&msg);
        w
    };
    let ok = || {
        let mut w = Writer::default();
        w.u64(OK);
        w
    };
    match tag {
        EVALUATE => Some(
            (|| {
                let dt = cmd.f64()?;
                let n = cmd.usize()?;
                let strains = (0..n).map(|_| cmd.strain()).collect::<Result<Vec<_>, _>>()?;
                let mut out = vec![BulkResponse { stress: Stress::zeros(), szz: 0.0, tangent: Tangent::zeros() }; n];
                local.pool.evaluate(&strains, dt, &mut out).map_err(|e| e.to_string())?;
                let mut w = ok();
                out.iter().for_each(|r| w.response(r));
                w.cost(&local.pool.rve_cost().unwrap_or_default());
                Ok::<_, String>(w)
            })()
            .unwrap_or_else(failed),
        ),
        COMMIT => Some(match local.pool.commit() {
            Ok(()) => {
                let mut w = ok();
                local.pool.infos().iter().for_each(|i| w.response(&i.committed));
                // The staggered scheme solves its RVEs while committing.
                w.cost(&local.pool.rve_cost().unwrap_or_default());
                // Per point: what rank 0 balances on.
                w.usizes(local.pool.points().iter().map(|p| p.counts.factorizations));
                w
            }
            Err(e) => failed(e.to_string()),
        }),
        REVERT => {
            local.pool.revert();
            None
        }
        MARK_LOCALIZED => {
            if let Ok(k) = cmd.index().and_then(|i| local.position(i)) {
                local.pool.mark_localized(k);
            }
            None
        }
        WRITE_VTU => Some(
            (|| {
                let k = local.position(cmd.index()?)?;
                let path = cmd.str()?;
                local.pool.write_rve_vtu(k, Path::new(&path)).map_err(|e| e.to_string())?;
                Ok(ok())
            })()
            .unwrap_or_else(failed),
        ),
        SAVE => Some(match local.pool.save_states() {
            Ok(states) => {
                let mut w = ok();
                w.u64(states.len() as u64);
                states.iter().for_each(|s| w.point_state(s));
                w
            }
            Err(e) => failed(e.to_string()),
        }),
        RESTORE => Some(
            (|| {
                let n = cmd.usize()?;
                let states = (0..n).map(|_| cmd.state()).collect::<Result<Vec<_>, _>>()?;
                local.pool.restore_states(&states).map_err(|e| e.to_string())?;
                Ok(ok())
            })()
            .unwrap_or_else(failed),
        ),
        EXTRACT => Some(
            (|| {
                let give = cmd.usizes()?;
                let states = local.extract(&give)?;
                let mut w = ok();
                states.iter().for_each(|s| w.point_state(s));
                Ok(w)
            })()
            .unwrap_or_else(failed),
        ),
        ADOPT => Some(
            (|| {
                let n = cmd.usize()?;
                let incoming = (0..n).map(|_| Ok((cmd.index()?, cmd.tangent()?, cmd.state()?))).collect::<Result<Vec<_>, String>>()?;
                local.adopt(incoming)?;
                Ok(ok())
            })()
            .unwrap_or_else(failed),
        ),
        other => Some(failed(format!("unknown command {other}"))),
    }
}

/// Rank 0's bookkeeping for moving points between ranks.
struct Balance {
    /// Check interval in commits (0: never).
    every: usize,
    /// Commits since the last check.
    since: usize,
    /// Factorizations of each point so far on its current rank, as last reported.
    counts: Vec<usize>,
    /// `counts` at the last check: the window is the difference.
    baseline: Vec<usize>,
    /// Checks that moved points, and points moved in all.
    rebalances: usize,
    moved: usize,
    /// A failed move leaves points nowhere: every later call fails with this.
    broken: Option<String>,
    /// Each rank's cost at the end of the last round with replies (rank 0 first).
    round_last: Vec<RveCost>,
    /// Over the rounds (evaluate, commit), each of which waits for its busiest rank: the sums of
    /// the largest and of the mean rank's work, factorizations and thread seconds.
    round_max: [f64; 2],
    round_mean: [f64; 2],
}

/// The distributed pool as rank 0 sees it: its own points in `local`, the rest on the other
/// ranks, the owner table, and a mirror of every point's state summary.
pub struct MpiPool {
    link: Rc<Link>,
    local: Local,
    mirror: Vec<PointInfo>,
    /// Rank of each point.
    owners: Vec<usize>,
    /// Each rank's points, ascending (the order of its pool and of its messages).
    members: Vec<Vec<usize>>,
    /// Cumulative RVE cost of each rank's pool (index 0 unused: rank 0's is `local`'s), as
    /// its last successful evaluate or commit reply reported it. A failed reply carries none; the
    /// next successful one brings the total up to date.
    rank_costs: Vec<RveCost>,
    balance: Balance,
}

impl MpiPool {
    /// Builds rank 0's points while the other ranks build theirs, then collects the virgin
    /// tangents of all points. Fails if any rank failed or disagrees on its point count.
    fn new(link: Rc<Link>, spec: PoolSpec) -> Result<MpiPool, String> {
        let (n, size) = (spec.links.len(), link.size);
        // Rank 0 only: the workers never decide a move. (The ranks' ready messages still owed
        // on an early return are collected by the `Link` drop.)
        let every = rebalance_every()?;
        let owners = round_robin(n, size);
        let members = members(&owners, size);
        let mut mirror: Vec<PointInfo> = Vec::with_capacity(n);
        let virgin = BulkResponse { stress: Stress::zeros(), szz: 0.0, tangent: Tangent::zeros() };
        for (cell, label, _) in &spec.links {
            mirror.push(PointInfo { cell: *cell, label: *label, localized: false, committed: virgin, initial_tangent: Tangent::zeros() });
        }
        let local = Local::new(spec, 0, size).map_err(|e| e.to_string());
        let mut first_err = local.as_ref().err().cloned();
        for r in link.workers() {
            let mut m = link.receive(r);
            let got = (|| {
                m.status().map_err(|e| format!("MPI rank {r}: {e}"))?;
                let k = m.usize()?;
                let expected = members[r].len();
                if k != expected {
                    return Err(format!("MPI rank {r} built {k} linked points, expected {expected} (did the config change while starting?)"));
                }
                for &i in &members[r] {
                    mirror[i].initial_tangent = m.tangent()?;
                    mirror[i].committed = m.response()?;
                }
                Ok(())
            })();
            if let (Err(e), None) = (got, &first_err) {
                first_err = Some(e);
            }
        }
        if let Some(e) = first_err {
            return Err(e);
        }
        let local = local?;
        for (&i, info) in members[0].iter().zip(local.pool.infos()) {
            mirror[i] = info;
        }
        let balance = Balance {
            every,
            since: 0,
            counts: vec![0; n],
            baseline: vec![0; n],
            rebalances: 0,
            moved: 0,
            broken: None,
            round_last: vec![RveCost::default(); size],
            round_max: [0.0; 2],
            round_mean: [0.0; 2],
        };
        Ok(MpiPool { link, local, mirror, owners, members, rank_costs: vec![RveCost::default(); size], balance })
    }

    /// Sends `msgs[r - 1]` to each worker and collects the replies, reading each OK payload with
    /// `read`; `local` runs on rank 0 between the sends and the receives. The error of the
    /// lowest failing rank is returned once all replies are in.
    fn round(
        &mut self,
        msgs: Vec<Writer>,
        local: impl FnOnce(&mut Local) -> Result<(), PoolError>,
        mut read: impl FnMut(&mut Vec<PointInfo>, usize, &mut Reader) -> Result<(), String>,
    ) -> Result<(), PoolError> {
        for (r, m) in self.link.workers().zip(msgs) {
            self.link.send(r, m, true);
        }
        let mut first = local(&mut self.local).err();
        for r in self.link.workers() {
            let mut m = self.link.receive(r);
            let got = m.status().and_then(|_| read(&mut self.mirror, r, &mut m));
            if let (Err(e), None) = (got, &first) {
                first = Some(PoolError::Distributed(e));
            }
        }
        first.map_or(Ok(()), Err)
    }

    /// Takes the cumulative costs the ranks reported in a round (`None`: no report).
    fn update_rank_costs(&mut self, costs: Vec<Option<RveCost>>) {
        for (slot, cost) in self.rank_costs.iter_mut().zip(costs) {
            if let Some(c) = cost {
                *slot = c;
            }
        }
        let now = self.costs_by_rank();
        let b = &mut self.balance;
        let work: Vec<RveCost> = now.iter().zip(&b.round_last).map(|(n, l)| n.since(l)).collect();
        let parts = [work.iter().map(|c| c.counts.factorizations as f64).collect::<Vec<_>>(), work.iter().map(thread_seconds).collect()];
        for (k, v) in parts.iter().enumerate() {
            b.round_max[k] += v.iter().copied().fold(0.0, f64::max);
            b.round_mean[k] += v.iter().sum::<f64>() / v.len() as f64;
        }
        b.round_last = now;
    }

    fn broadcast(&self, tag: u64) -> Vec<Writer> {
        self.link.workers().map(|_| Writer::new(tag)).collect()
    }

    /// The error of an earlier failed move, which every later call repeats.
    fn check_broken(&self) -> Result<(), PoolError> {
        self.balance.broken.as_ref().map_or(Ok(()), |e| Err(PoolError::Distributed(e.clone())))
    }

    /// Reassigns the points by their factorizations since the last check ([`lpt`]) if the
    /// ranks were unbalanced ([`worth_moving`]), and moves each point whose rank changes: its
    /// old rank sends its state (and drops it), rank 0 passes it on, the new rank rebuilds the
    /// RVE from it. Runs before the first evaluation of a step, i.e. after the VTU files of the
    /// last one were written by the ranks that computed them (a moved RVE has no cell outputs
    /// until its next solve). Localized points stay where they are (they cost nothing more).
    fn rebalance(&mut self) -> Result<(), PoolError> {
        let (n, size) = (self.mirror.len(), self.link.size);
        let b = &mut self.balance;
        let window: Vec<u64> = b.counts.iter().zip(&b.baseline).map(|(c, s)| c.saturating_sub(*s) as u64).collect();
        b.baseline.clone_from(&b.counts);
        let pinned: Vec<bool> = self.mirror.iter().map(|m| m.localized).collect();
        let new = lpt(&window, &self.owners, &pinned, size);
        if !worth_moving(&loads(&window, &self.owners, size), &loads(&window, &new, size)) {
            return Ok(());
        }
        let moving: Vec<usize> = (0..n).filter(|&i| new[i] != self.owners[i]).collect();
        let give: Vec<Vec<usize>> = (0..size).map(|r| moving.iter().copied().filter(|&i| self.owners[i] == r).collect()).collect();
        let msgs = self
            .link
            .workers()
            .map(|r| {
                let mut w = Writer::new(EXTRACT);
                w.usizes(give[r].iter().copied());
                w
            })
            .collect();
        let mut states: Vec<Option<PointState>> = vec![None; n];
        let mut mine = Vec::new();
        self.round(
            msgs,
            |l| l.extract(&give[0]).map(|s| mine = s).map_err(PoolError::Distributed),
            |_, r, m| {
                for &i in &give[r] {
                    states[i] = Some(m.state()?);
                }
                Ok(())
            },
        )?;
        for (&i, s) in give[0].iter().zip(mine) {
            states[i] = Some(s);
        }
        let mut incoming: Vec<Vec<(usize, Tangent, PointState)>> = vec![Vec::new(); size];
        for &i in &moving {
            let s = states[i].take().ok_or_else(|| PoolError::State(format!("linked point {i} was not handed over by MPI rank {}", self.owners[i])))?;
            incoming[new[i]].push((i, self.mirror[i].initial_tangent, s));
        }
        let msgs = self
            .link
            .workers()
            .map(|r| {
                let mut w = Writer::new(ADOPT);
                w.u64(incoming[r].len() as u64);
                for (i, t, s) in &incoming[r] {
                    w.u64(*i as u64);
                    w.tangent(t);
                    w.point_state(s);
                }
                w
            })
            .collect();
        let mine = std::mem::take(&mut incoming[0]);
        self.round(msgs, |l| l.adopt(mine).map_err(PoolError::Distributed), |_, _, _| Ok(()))?;
        self.owners = new;
        self.members = members(&self.owners, size);
        let b = &mut self.balance;
        for &i in &moving {
            // The new rank counts from zero.
            (b.counts[i], b.baseline[i]) = (0, 0);
        }
        b.rebalances += 1;
        b.moved += moving.len();
        Ok(())
    }

    /// Each rank's RVE cost so far (rank 0's own pool first).
    fn costs_by_rank(&self) -> Vec<RveCost> {
        std::iter::once(self.local.pool.rve_cost().unwrap_or_default()).chain(self.rank_costs.iter().skip(1).copied()).collect()
    }
}

/// Rank 0 reports the moves and each rank's summed RVE work (what the balancing evens out)
/// when the pool goes away at the end of the run.
impl Drop for MpiPool {
    fn drop(&mut self) {
        let costs = self.costs_by_rank();
        let facts: Vec<f64> = costs.iter().map(|c| c.counts.factorizations as f64).collect();
        let secs: Vec<f64> = costs.iter().map(thread_seconds).collect();
        let b = &self.balance;
        let per_round = |k: usize| if b.round_mean[k] > 0.0 { b.round_max[k] / b.round_mean[k] } else { 1.0 };
        let list = |v: &[f64], p: usize| v.iter().map(|x| format!("{x:.p$}")).collect::<Vec<_>>().join(" ");
        eprintln!(
            "multifrac: MPI balance: checked every {} commits, {} rebalances moved {} points; per rank RVE factorizations {} (max/mean {:.3}), RVE thread seconds {} (max/mean {:.3}); summed over the rounds, busiest over mean rank: factorizations {:.3}, thread seconds {:.3}",
            self.balance.every,
            self.balance.rebalances,
            self.balance.moved,
            list(&facts, 0),
            imbalance(&facts),
            list(&secs, 2),
            imbalance(&secs),
            per_round(0),
            per_round(1)
        );
    }
}

impl PointPool for MpiPool {
    fn evaluate(&mut self, strains: &[Strain], dt: f64, out: &mut [BulkResponse]) -> Result<(), PoolError> {
        self.check_broken()?;
        if self.balance.every > 0 && self.balance.since >= self.balance.every {
            self.balance.since = 0;
            if let Err(e) = self.rebalance() {
                self.balance.broken = Some(format!("moving linked points between MPI ranks failed: {e}"));
                self.check_broken()?;
            }
        }
        let members = self.members.clone();
        let msgs = self
            .link
            .workers()
            .map(|r| {
                let mut w = Writer::new(EVALUATE);
                w.f64(dt);
                w.u64(members[r].len() as u64);
                members[r].iter().for_each(|&i| w.strain(&strains[i]));
                w
            })
            .collect();
        let mut mine: Vec<BulkResponse> = members[0].iter().map(|&i| out[i]).collect();
        let my_strains: Vec<Strain> = members[0].iter().map(|&i| strains[i]).collect();
        let mut theirs = vec![Vec::new(); self.link.size];
        let mut costs = vec![None; self.link.size];
        self.round(
            msgs,
            |l| l.pool.evaluate(&my_strains, dt, &mut mine),
            |_, r, m| {
                theirs[r] = members[r].iter().map(|_| m.response()).collect::<Result<Vec<_>, _>>()?;
                costs[r] = Some(m.cost()?);
                Ok(())
            },
        )?;
        self.update_rank_costs(costs);
        theirs[0] = mine;
        for (r, responses) in theirs.into_iter().enumerate() {
            for (&i, resp) in members[r].iter().zip(responses) {
                out[i] = resp;
            }
        }
        Ok(())
    }

    fn commit(&mut self) -> Result<(), PoolError> {
        self.check_broken()?;
        let members = self.members.clone();
        let msgs = self.broadcast(COMMIT);
        let mut costs = vec![None; self.link.size];
        let mut reported: Vec<(usize, usize)> = Vec::new();
        self.round(
            msgs,
            |l| l.pool.commit(),
            |mirror, r, m| {
                for &i in &members[r] {
                    mirror[i].committed = m.response()?;
                }
                costs[r] = Some(m.cost()?);
                let c = m.usizes()?;
                if c.len() != members[r].len() {
                    return Err(format!("MPI rank {r} reported the cost of {} points, it has {}", c.len(), members[r].len()));
                }
                reported.extend(members[r].iter().copied().zip(c));
                Ok(())
            },
        )?;
        self.update_rank_costs(costs);
        for (i, c) in reported {
            self.balance.counts[i] = c;
        }
        for ((&i, info), p) in members[0].iter().zip(self.local.pool.infos()).zip(self.local.pool.points()) {
            self.mirror[i].committed = info.committed;
            self.balance.counts[i] = p.counts.factorizations;
        }
        self.balance.since += 1;
        Ok(())
    }

    fn revert(&mut self) {
        for r in self.link.workers() {
            self.link.send(r, Writer::new(REVERT), false);
        }
        self.local.pool.revert();
    }
}

impl LinkedPool for MpiPool {
    fn infos(&self) -> Vec<PointInfo> {
        self.mirror.clone()
    }

    /// All ranks' cost: rank 0's pool plus the totals the others last reported.
    fn rve_cost(&self) -> Option<RveCost> {
        let local = self.local.pool.rve_cost()?;
        Some(self.rank_costs.iter().skip(1).fold(local, |sum, c| sum + *c))
    }

    fn mark_localized(&mut self, i: usize) {
        self.mirror[i].localized = true;
        match self.owners[i] {
            0 => {
                if let Ok(k) = self.local.position(i) {
                    self.local.pool.mark_localized(k);
                }
            }
            r => {
                let mut w = Writer::new(MARK_LOCALIZED);
                w.u64(i as u64);
                self.link.send(r, w, false);
            }
        }
    }

    fn write_rve_vtu(&mut self, i: usize, path: &Path) -> Result<(), PoolError> {
        match self.owners[i] {
            0 => {
                let k = self.local.position(i).map_err(PoolError::Distributed)?;
                self.local.pool.write_rve_vtu(k, path)
            }
            r => {
                let mut w = Writer::new(WRITE_VTU);
                w.u64(i as u64);
                w.string(&path.to_string_lossy());
                self.link.send(r, w, true);
                Ok(self.link.receive(r).status().map_err(|e| format!("MPI rank {r}: {e}"))?)
            }
        }
    }

    fn save_states(&mut self) -> Result<Vec<PointState>, PoolError> {
        let n = self.mirror.len();
        let members = self.members.clone();
        let mut slots: Vec<Option<PointState>> = vec![None; n];
        let msgs = self.broadcast(SAVE);
        let mut mine = Vec::new();
        self.round(
            msgs,
            |l| l.pool.save_states().map(|s| mine = s),
            |_, r, m| {
                let k = m.usize()?;
                if k != members[r].len() {
                    return Err(format!("MPI rank {r} saved {k} points"));
                }
                for &i in &members[r] {
                    slots[i] = Some(m.state()?);
                }
                Ok(())
            },
        )?;
        for (&i, s) in members[0].iter().zip(mine) {
            slots[i] = Some(s);
        }
        slots.into_iter().enumerate().map(|(i, s)| s.ok_or_else(|| PoolError::State(format!("no saved state for linked point {i}")))).collect()
    }

    fn restore_states(&mut self, states: &[PointState]) -> Result<(), PoolError> {
        let n = self.mirror.len();
        if states.len() != n {
            return Err(PoolError::State(format!("{} saved points for {n} linked points", states.len())));
        }
        let members = self.members.clone();
        let msgs = self
            .link
            .workers()
            .map(|r| {
                let mut w = Writer::new(RESTORE);
                w.u64(members[r].len() as u64);
                members[r].iter().for_each(|&i| w.point_state(&states[i]));
                w
            })
            .collect();
        let mine: Vec<PointState> = members[0].iter().map(|&i| states[i].clone()).collect();
        self.round(msgs, |l| l.pool.restore_states(&mine), |_, _, _| Ok(()))?;
        for (m, s) in self.mirror.iter_mut().zip(states) {
            m.committed = s.committed;
            m.localized = s.localized;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    //! The assignment rule on cases worked by hand (docs of [`lpt`]: largest first, least
    //! loaded rank, ties to the current owner, then the lowest rank; pinned points stay).
    use super::*;

    /// Costs 5 9 2 7 3 4 0 on 2 ranks, round-robin owners, point 6 pinned (localized). By hand:
    /// 1 (9) → rank 1 (tie at 0, its owner); 3 (7) → 0; 0 (5) → 0 (7 < 9); 5 (4) → 1 (9 < 12);
    /// 4 (3) → 0 (12 < 13); 2 (2) → 1 (13 < 15). Loads 15 and 15, from 10 and 20 before:
    /// imbalance 20/15 = 1.33, so the move is worth it; points 2 and 3 change rank.
    #[test]
    fn lpt_two_ranks_by_hand() {
        let costs = [5, 9, 2, 7, 3, 4, 0];
        let current = round_robin(7, 2);
        let pinned = [false, false, false, false, false, false, true];
        let new = lpt(&costs, &current, &pinned, 2);
        assert_eq!(new, vec![0, 1, 1, 0, 0, 1, 0]);
        assert_eq!(loads(&costs, &current, 2), vec![10, 20]);
        assert_eq!(loads(&costs, &new, 2), vec![15, 15]);
        assert!(worth_moving(&loads(&costs, &current, 2), &loads(&costs, &new, 2)));
    }

    /// Costs 10 1 1 1 1 1 on 3 ranks, round-robin owners. By hand: 0 → 0; 1 → 1 and 2 → 2 (ties
    /// at 0, their owners); 3 → 1 (least load 1 at ranks 1 and 2, owner 0 is not among them:
    /// lowest); 4 → 2 (least 1, owner 1 has 2); 5 → 2 (least 2 at ranks 1 and 2, its owner).
    /// Loads 10 2 3 (before 11 2 2).
    #[test]
    fn lpt_three_ranks_by_hand() {
        let costs = [10, 1, 1, 1, 1, 1];
        let new = lpt(&costs, &round_robin(6, 3), &[false; 6], 3);
        assert_eq!(new, vec![0, 1, 2, 1, 2, 2]);
        assert_eq!(loads(&costs, &new, 3), vec![10, 2, 3]);
    }

    /// Equal costs: every tie goes to the current owner, so nothing moves, and a balanced
    /// assignment is never worth moving; nor is an unbalanced one that LPT cannot improve
    /// (one point carrying everything).
    #[test]
    fn lpt_keeps_a_balanced_assignment() {
        let current = round_robin(5, 2);
        assert_eq!(lpt(&[3; 5], &current, &[false; 5], 2), current);
        assert!(!worth_moving(&[9, 6], &[9, 6]));
        assert!(!worth_moving(&[10, 10], &[10, 10]));
        assert!(!worth_moving(&[0, 0], &[0, 0]));
        assert_eq!(members(&[1, 0, 1, 1], 2), vec![vec![1], vec![0, 2, 3]]);
    }
}

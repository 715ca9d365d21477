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
//! reply still owed, so no rank is left blocked. Messages are [`Command`]s and [`Reply`]s in
//! postcard's wire format (f64 as its bits), so a value arrives exactly as it was sent.
use crate::input::{BadInput, InputLocation};
use crate::run_config::{build_run_with, PoolSpec};
use anyhow::Result;
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::Threading;
use multifrac::homogenize::{RveDefinition, TangentMethod};
use multifrac::material::BulkResponse;
use multifrac::model::{PointPool, SolveCounts};
use multifrac::multiscale::{Distribution, LinkedPoint, LinkedPool, PointInfo, PointState, RveCost, RvePool};
use multifrac::solver::{NewtonSettings, PoolError};
use multifrac::voigt::{Strain, Stress, Tangent};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::rc::Rc;
use std::sync::Arc;
use std::time::Duration;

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

/// The check interval from [`REBALANCE_ENV`] (unset: the default); a bad value is bad input
/// naming the variable, refused before the run starts.
pub(crate) fn rebalance_every() -> Result<usize, BadInput> {
    match std::env::var_os(REBALANCE_ENV) {
        None => Ok(DEFAULT_REBALANCE_EVERY),
        Some(v) => v.to_str().and_then(|t| t.trim().parse().ok()).ok_or_else(|| BadInput {
            at: InputLocation::Environment(format!("{REBALANCE_ENV}={:?}", v.to_string_lossy())),
            problem: "expected a whole number of commits (0: never rebalance)".into(),
        }),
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

/// Why the distributed pool failed: the rank, what the message was about ([`Kind`]) and what
/// was expected.
#[derive(Debug, thiserror::Error)]
pub enum MpiError {
    /// A message that does not decode (truncated, or sent by another build of multifrac).
    #[error("MPI rank {rank}: truncated or malformed {kind} message ({len} bytes), expected {expected}: {source}")]
    Malformed { rank: usize, kind: Kind, len: usize, expected: &'static str, source: postcard::Error },
    /// A well-formed reply of another kind than the command asks for.
    #[error("MPI rank {rank}: answered the {kind} command with {got}, expected {expected}")]
    Unexpected { rank: usize, kind: Kind, got: &'static str, expected: &'static str },
    /// The rank carried out the command and it failed there (its message).
    #[error("MPI rank {rank}: {kind} failed: {message}")]
    Failed { rank: usize, kind: Kind, message: String },
    /// A reply about another number of points than the rank holds.
    #[error("MPI rank {rank}: its {kind} reply covers {got} linked points, expected {expected}")]
    PointCount { rank: usize, kind: Kind, got: usize, expected: usize },
    /// A rank built another number of points than its share of the config.
    #[error("MPI rank {rank} built {got} linked points, expected {expected} (did the config change while starting?)")]
    Built { rank: usize, got: usize, expected: usize },
    /// A reply that left out the state of a point the rank holds.
    #[error("MPI rank {rank}: no state of linked point {point} in its {kind} reply")]
    MissingState { rank: usize, kind: Kind, point: usize },
    /// A command named a point the rank does not hold.
    #[error("linked point {point} is not on MPI rank {rank}")]
    NotHere { rank: usize, point: usize },
    /// A point handed to a rank that holds it already.
    #[error("linked point {point} is already on MPI rank {rank}")]
    AlreadyHere { rank: usize, point: usize },
    /// A point index beyond the config's linked points.
    #[error("MPI rank {rank}: no linked point {point} ({count} points)")]
    NoSuchPoint { rank: usize, point: usize, count: usize },
    /// An RVE output path that cannot travel as text to the rank that writes it.
    #[error("{path:?}: not valid UTF-8, so it cannot be sent to MPI rank {rank}")]
    Path { rank: usize, path: PathBuf },
    #[error("only MPI rank 0 builds the distributed pool")]
    NotRoot,
    /// The pool of this rank failed (the message is the pool's: a worker's reaches rank 0 as
    /// [`MpiError::Failed`], which names the rank).
    #[error("{source}")]
    Pool { rank: usize, source: Box<PoolError> },
    /// A failed move left points nowhere; every later call repeats it.
    #[error("moving linked points between MPI ranks failed: {0}")]
    Broken(Arc<PoolError>),
}

impl MpiError {
    fn unexpected(rank: usize, kind: Kind, got: &Reply) -> MpiError {
        MpiError::Unexpected { rank, kind, got: got.name(), expected: kind.reply() }
    }
}

/// A distributed pool's error as the core sees it.
fn distributed(e: MpiError) -> PoolError {
    PoolError::Distributed(Box::new(e))
}

/// What a message is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A worker's first message: its points built, or why not.
    Setup,
    /// A command to a worker, before it is decoded.
    Command,
    Evaluate,
    Commit,
    WriteVtu,
    Save,
    Restore,
    Extract,
    Adopt,
}

impl Kind {
    /// The reply a command of this kind asks for.
    fn reply(self) -> &'static str {
        match self {
            Kind::Setup => "the virgin tangents and committed responses of its points",
            Kind::Command => "a command",
            Kind::Evaluate => "the responses and RVE cost of its points",
            Kind::Commit => "the committed responses, RVE cost and factorization counts of its points",
            Kind::Save | Kind::Extract => "the states of its points",
            Kind::WriteVtu | Kind::Restore | Kind::Adopt => "an acknowledgement",
        }
    }
}

impl std::fmt::Display for Kind {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(match self {
            Kind::Setup => "setup",
            Kind::Command => "command",
            Kind::Evaluate => "evaluate",
            Kind::Commit => "commit",
            Kind::WriteVtu => "write-VTU",
            Kind::Save => "save",
            Kind::Restore => "restore",
            Kind::Extract => "extract",
            Kind::Adopt => "adopt",
        })
    }
}

/// A point handed to a rank: global index, virgin tangent, state.
type Incoming = (usize, Tangent, PointState);

/// A command of rank 0 to a worker; point lists are the worker's points in its pool order.
#[derive(Serialize, Deserialize)]
enum Command {
    /// Solve the points at their strains over a step of `dt`.
    Evaluate {
        dt: f64,
        strains: Vec<Strain>,
    },
    Commit,
    Revert,
    MarkLocalized {
        point: usize,
    },
    WriteVtu {
        point: usize,
        path: String,
    },
    Save,
    Restore {
        states: Vec<PointState>,
    },
    /// Give up the listed points (ascending): reply with their states and drop them.
    Extract {
        points: Vec<usize>,
    },
    /// Take over the listed points (ascending).
    Adopt {
        points: Vec<Incoming>,
    },
    Stop,
}

impl Command {
    /// Whether the worker answers (rank 0 counts the replies owed).
    fn has_reply(&self) -> bool {
        !matches!(self, Command::Revert | Command::MarkLocalized { .. } | Command::Stop)
    }
}

/// A worker's answer to [`Command`] (and its first message, [`Reply::Ready`]).
#[derive(Serialize, Deserialize)]
enum Reply {
    /// The virgin tangent and committed response of each point.
    Ready {
        points: Vec<(Tangent, BulkResponse)>,
    },
    /// The responses and the pool's cumulative RVE cost.
    Evaluated {
        responses: Vec<BulkResponse>,
        #[serde(with = "RveCostDef")]
        cost: RveCost,
    },
    /// The committed responses, the cumulative cost (the staggered scheme solves while
    /// committing) and each point's factorizations on this rank (what rank 0 balances on).
    Committed {
        responses: Vec<BulkResponse>,
        #[serde(with = "RveCostDef")]
        cost: RveCost,
        factorizations: Vec<usize>,
    },
    States {
        states: Vec<PointState>,
    },
    Done,
    Failed {
        message: String,
    },
}

impl Reply {
    fn name(&self) -> &'static str {
        match self {
            Reply::Ready { .. } => "its setup",
            Reply::Evaluated { .. } => "responses",
            Reply::Committed { .. } => "committed responses",
            Reply::States { .. } => "point states",
            Reply::Done => "an acknowledgement",
            Reply::Failed { .. } => "a failure",
        }
    }

    /// A reply that is only an acknowledgement.
    fn done(self, rank: usize, kind: Kind) -> Result<(), MpiError> {
        match self {
            Reply::Done => Ok(()),
            other => Err(MpiError::unexpected(rank, kind, &other)),
        }
    }
}

/// Serde's view of [`RveCost`] and [`SolveCounts`] (the core derives no serde for them): the
/// derives name every field, so a field added there does not compile until it travels too.
#[derive(Serialize, Deserialize)]
#[serde(remote = "RveCost")]
struct RveCostDef {
    solve: Duration,
    tangent: Duration,
    evaluations: usize,
    failed: Duration,
    #[serde(with = "SolveCountsDef")]
    counts: SolveCounts,
}

#[derive(Serialize, Deserialize)]
#[serde(remote = "SolveCounts")]
struct SolveCountsDef {
    newton_iterations: usize,
    factorizations: usize,
    rank_updates: usize,
}

/// The bytes of a message. postcard fails only on a sequence of unknown length or a
/// `Serialize` that reports an error (a path that is not UTF-8); the messages hold neither
/// (paths travel as checked `String`s), so a failure here is a bug of this module.
fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    postcard::to_allocvec(msg).unwrap_or_else(|e| unreachable!("an MPI message could not be encoded: {e}"))
}

/// A message from `rank` about `kind`; a short or malformed one is an error naming both.
fn decode<T: DeserializeOwned>(buf: &[u8], rank: usize, kind: Kind) -> Result<T, MpiError> {
    postcard::from_bytes(buf).map_err(|source| MpiError::Malformed { rank, kind, len: buf.len(), expected: kind.reply(), source })
}

/// An error unless a reply covers `expected` points.
fn check_count(rank: usize, kind: Kind, got: usize, expected: usize) -> Result<(), MpiError> {
    if got == expected {
        Ok(())
    } else {
        Err(MpiError::PointCount { rank, kind, got, expected })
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
    fn send(&self, rank: usize, cmd: &Command) {
        self.world.process_at_rank(rank as i32).send(&encode(cmd)[..]);
        if cmd.has_reply() {
            self.owed.borrow_mut()[rank] += 1;
        }
    }

    fn receive_bytes(&self, rank: usize) -> Vec<u8> {
        let (buf, _) = self.world.process_at_rank(rank as i32).receive_vec::<u8>();
        let mut owed = self.owed.borrow_mut();
        owed[rank] = owed[rank].saturating_sub(1);
        buf
    }

    /// The reply of `rank` to a command of `kind`; a failure it reports is an error.
    fn receive(&self, rank: usize, kind: Kind) -> Result<Reply, MpiError> {
        match decode(&self.receive_bytes(rank), rank, kind)? {
            Reply::Failed { message } => Err(MpiError::Failed { rank, kind, message }),
            reply => Ok(reply),
        }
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
                self.receive_bytes(r);
            }
            self.send(r, &Command::Stop);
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

    /// Rank 0's pool builder for [`build_run_with`], checking the balance every `every`
    /// commits ([`rebalance_every`]).
    pub fn pool(&self, spec: PoolSpec, every: usize) -> Result<Option<Box<dyn LinkedPool>>, MpiError> {
        let link = self.link.clone().ok_or(MpiError::NotRoot)?;
        Ok(Some(Box::new(MpiPool::new(link, spec, every)?)))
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
        let failed = |e: &dyn std::fmt::Display| (None, Reply::Failed { message: e.to_string() });
        let (mut local, ready) = match built.map(|_| spec.map(|s| Local::new(s, rank, size)).transpose()) {
            Ok(Ok(local)) => {
                let points = local.as_ref().map(|l| l.pool.infos().iter().map(|i| (i.initial_tangent, i.committed)).collect()).unwrap_or_default();
                (local, Reply::Ready { points })
            }
            Ok(Err(e)) => failed(&e),
            Err(e) => failed(&e),
        };
        let root = self.world.process_at_rank(0);
        root.send(&encode(&ready)[..]);
        loop {
            let (buf, _) = root.receive_vec::<u8>();
            let reply = match decode::<Command>(&buf, 0, Kind::Command) {
                Ok(Command::Stop) => return Ok(ExitCode::SUCCESS),
                // Rank 0 sends nothing but Stop to a rank whose setup failed.
                Ok(cmd) => match local.as_mut() {
                    Some(l) => serve_command(l, cmd),
                    None => None,
                },
                // Another build of multifrac on rank 0: say so rather than guess the command.
                Err(e) => Some(Reply::Failed { message: format!("MPI rank {rank}: {e}") }),
            };
            if let Some(reply) = reply {
                root.send(&encode(&reply)[..]);
            }
        }
    }
}

/// One rank's share of the points: its pool, which global point each of the pool's points is,
/// and what it needs to build the RVE of a point it takes over.
struct Local {
    rank: usize,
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
        Ok(Local { rank, pool, global, links: spec.links, method: spec.method, newton: spec.newton })
    }

    /// Position of global point `i` in the pool.
    fn position(&self, i: usize) -> Result<usize, MpiError> {
        self.global.binary_search(&i).map_err(|_| MpiError::NotHere { rank: self.rank, point: i })
    }

    /// Takes the points `give` (ascending) out of the pool and returns their states, in order.
    fn extract(&mut self, give: &[usize]) -> Result<Vec<PointState>, MpiError> {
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

    /// Takes over the points `incoming` (ascending), each on a fresh RVE of its definition,
    /// merged into the pool in global order.
    fn adopt(&mut self, incoming: Vec<Incoming>) -> Result<(), MpiError> {
        let mut new = Vec::with_capacity(incoming.len());
        for (i, tangent, state) in incoming {
            let (cell, label, def) = self.links.get(i).ok_or(MpiError::NoSuchPoint { rank: self.rank, point: i, count: self.links.len() })?;
            if self.global.binary_search(&i).is_ok() {
                return Err(MpiError::AlreadyHere { rank: self.rank, point: i });
            }
            let point = LinkedPoint::from_state(*cell, *label, def, self.method, self.newton, tangent, &state)
                .map_err(|source| MpiError::Pool { rank: self.rank, source: Box::new(source) })?;
            new.push((i, point));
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
fn serve_command(local: &mut Local, cmd: Command) -> Option<Reply> {
    let failed = |e: &dyn std::fmt::Display| Reply::Failed { message: e.to_string() };
    let done = |r: Result<(), PoolError>| r.map_or_else(|e| failed(&e), |()| Reply::Done);
    Some(match cmd {
        Command::Evaluate { dt, strains } => {
            let mut out = vec![BulkResponse { stress: Stress::zeros(), szz: 0.0, tangent: Tangent::zeros() }; strains.len()];
            match local.pool.evaluate(&strains, dt, &mut out) {
                Ok(()) => Reply::Evaluated { responses: out, cost: local.pool.rve_cost().unwrap_or_default() },
                Err(e) => failed(&e),
            }
        }
        Command::Commit => match local.pool.commit() {
            Ok(()) => Reply::Committed {
                responses: local.pool.infos().iter().map(|i| i.committed).collect(),
                cost: local.pool.rve_cost().unwrap_or_default(),
                factorizations: local.pool.points().iter().map(|p| p.counts.factorizations).collect(),
            },
            Err(e) => failed(&e),
        },
        Command::Revert => {
            local.pool.revert();
            return None;
        }
        Command::MarkLocalized { point } => {
            if let Ok(k) = local.position(point) {
                local.pool.mark_localized(k);
            }
            return None;
        }
        Command::WriteVtu { point, path } => match local.position(point) {
            Ok(k) => done(local.pool.write_rve_vtu(k, Path::new(&path))),
            Err(e) => failed(&e),
        },
        Command::Save => local.pool.save_states().map_or_else(|e| failed(&e), |states| Reply::States { states }),
        Command::Restore { states } => done(local.pool.restore_states(&states)),
        Command::Extract { points } => local.extract(&points).map_or_else(|e| failed(&e), |states| Reply::States { states }),
        Command::Adopt { points } => local.adopt(points).map_or_else(|e| failed(&e), |()| Reply::Done),
        // The serving loop ends on Stop before it gets here.
        Command::Stop => return None,
    })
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
    broken: Option<Arc<PoolError>>,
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
    fn new(link: Rc<Link>, spec: PoolSpec, every: usize) -> Result<MpiPool, MpiError> {
        let (n, size) = (spec.links.len(), link.size);
        // Rank 0 only: the workers never decide a move. (The ranks' ready messages still owed
        // on an early return are collected by the `Link` drop.)
        let owners = round_robin(n, size);
        let members = members(&owners, size);
        let mut mirror: Vec<PointInfo> = Vec::with_capacity(n);
        let virgin = BulkResponse { stress: Stress::zeros(), szz: 0.0, tangent: Tangent::zeros() };
        for (cell, label, _) in &spec.links {
            mirror.push(PointInfo { cell: *cell, label: *label, localized: false, committed: virgin, initial_tangent: Tangent::zeros() });
        }
        let local = Local::new(spec, 0, size).map_err(|source| MpiError::Pool { rank: 0, source: Box::new(source) });
        let mut first_err = None;
        for r in link.workers() {
            let got = link.receive(r, Kind::Setup).and_then(|reply| match reply {
                Reply::Ready { points } if points.len() == members[r].len() => {
                    for (&i, (tangent, committed)) in members[r].iter().zip(points) {
                        (mirror[i].initial_tangent, mirror[i].committed) = (tangent, committed);
                    }
                    Ok(())
                }
                Reply::Ready { points } => Err(MpiError::Built { rank: r, got: points.len(), expected: members[r].len() }),
                other => Err(MpiError::unexpected(r, Kind::Setup, &other)),
            });
            if let (Err(e), None) = (got, &first_err) {
                first_err = Some(e);
            }
        }
        // Rank 0's own failure first, then the lowest failing rank's.
        let local = local?;
        if let Some(e) = first_err {
            return Err(e);
        }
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
        kind: Kind,
        msgs: Vec<Command>,
        local: impl FnOnce(&mut Local) -> Result<(), PoolError>,
        mut read: impl FnMut(&mut Vec<PointInfo>, usize, Reply) -> Result<(), MpiError>,
    ) -> Result<(), PoolError> {
        for (r, m) in self.link.workers().zip(&msgs) {
            self.link.send(r, m);
        }
        let mut first = local(&mut self.local).err();
        for r in self.link.workers() {
            let got = self.link.receive(r, kind).and_then(|reply| read(&mut self.mirror, r, reply));
            if let (Err(e), None) = (got, &first) {
                first = Some(distributed(e));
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

    /// The same command to every worker.
    fn broadcast(&self, cmd: impl Fn() -> Command) -> Vec<Command> {
        self.link.workers().map(|_| cmd()).collect()
    }

    /// The error of an earlier failed move, which every later call repeats.
    fn check_broken(&self) -> Result<(), PoolError> {
        self.balance.broken.as_ref().map_or(Ok(()), |e| Err(distributed(MpiError::Broken(e.clone()))))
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
        let msgs = self.link.workers().map(|r| Command::Extract { points: give[r].clone() }).collect();
        let mut states: Vec<Option<PointState>> = vec![None; n];
        let mut mine = Vec::new();
        self.round(
            Kind::Extract,
            msgs,
            |l| l.extract(&give[0]).map(|s| mine = s).map_err(distributed),
            |_, r, reply| match reply {
                Reply::States { states: got } => {
                    check_count(r, Kind::Extract, got.len(), give[r].len())?;
                    give[r].iter().zip(got).for_each(|(&i, s)| states[i] = Some(s));
                    Ok(())
                }
                other => Err(MpiError::unexpected(r, Kind::Extract, &other)),
            },
        )?;
        for (&i, s) in give[0].iter().zip(mine) {
            states[i] = Some(s);
        }
        let mut incoming: Vec<Vec<Incoming>> = vec![Vec::new(); size];
        for &i in &moving {
            let s = states[i].take().ok_or_else(|| distributed(MpiError::MissingState { rank: self.owners[i], kind: Kind::Extract, point: i }))?;
            incoming[new[i]].push((i, self.mirror[i].initial_tangent, s));
        }
        let msgs = self.link.workers().map(|r| Command::Adopt { points: std::mem::take(&mut incoming[r]) }).collect();
        let mine = std::mem::take(&mut incoming[0]);
        self.round(Kind::Adopt, msgs, |l| l.adopt(mine).map_err(distributed), |_, r, reply| reply.done(r, Kind::Adopt))?;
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
        let d = self.distribution_now();
        let facts: Vec<f64> = d.factorizations_by_rank.iter().map(|&f| f as f64).collect();
        let list = |v: &[f64], p: usize| v.iter().map(|x| format!("{x:.p$}")).collect::<Vec<_>>().join(" ");
        eprintln!(
            "multifrac: MPI balance: checked every {} commits, {} rebalances moved {} points; per rank RVE factorizations {} (max/mean {:.3}), RVE thread seconds {} (max/mean {:.3}); summed over the rounds, busiest over mean rank: factorizations {:.3}, thread seconds {:.3}",
            d.rebalance_every,
            d.rebalances,
            d.moved_points,
            list(&facts, 0),
            imbalance(&facts),
            list(&d.thread_seconds_by_rank, 2),
            imbalance(&d.thread_seconds_by_rank),
            d.rounds_busiest_over_mean[0],
            d.rounds_busiest_over_mean[1]
        );
    }
}

impl MpiPool {
    /// The balance so far, as `summary.json` and the closing stderr line report it.
    fn distribution_now(&self) -> Distribution {
        let costs = self.costs_by_rank();
        let b = &self.balance;
        let per_round = |k: usize| if b.round_mean[k] > 0.0 { b.round_max[k] / b.round_mean[k] } else { 1.0 };
        Distribution {
            ranks: self.link.size,
            rebalance_every: b.every,
            rebalances: b.rebalances,
            moved_points: b.moved,
            factorizations_by_rank: costs.iter().map(|c| c.counts.factorizations).collect(),
            thread_seconds_by_rank: costs.iter().map(thread_seconds).collect(),
            rounds_busiest_over_mean: [per_round(0), per_round(1)],
        }
    }
}

impl PointPool for MpiPool {
    fn evaluate(&mut self, strains: &[Strain], dt: f64, out: &mut [BulkResponse]) -> Result<(), PoolError> {
        self.check_broken()?;
        if self.balance.every > 0 && self.balance.since >= self.balance.every {
            self.balance.since = 0;
            if let Err(e) = self.rebalance() {
                self.balance.broken = Some(Arc::new(e));
                self.check_broken()?;
            }
        }
        let members = self.members.clone();
        let msgs = self.link.workers().map(|r| Command::Evaluate { dt, strains: members[r].iter().map(|&i| strains[i]).collect() }).collect();
        let mut mine: Vec<BulkResponse> = members[0].iter().map(|&i| out[i]).collect();
        let my_strains: Vec<Strain> = members[0].iter().map(|&i| strains[i]).collect();
        let mut theirs = vec![Vec::new(); self.link.size];
        let mut costs = vec![None; self.link.size];
        self.round(
            Kind::Evaluate,
            msgs,
            |l| l.pool.evaluate(&my_strains, dt, &mut mine),
            |_, r, reply| match reply {
                Reply::Evaluated { responses, cost } => {
                    check_count(r, Kind::Evaluate, responses.len(), members[r].len())?;
                    (theirs[r], costs[r]) = (responses, Some(cost));
                    Ok(())
                }
                other => Err(MpiError::unexpected(r, Kind::Evaluate, &other)),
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
        let msgs = self.broadcast(|| Command::Commit);
        let mut costs = vec![None; self.link.size];
        let mut reported: Vec<(usize, usize)> = Vec::new();
        self.round(
            Kind::Commit,
            msgs,
            |l| l.pool.commit(),
            |mirror, r, reply| match reply {
                Reply::Committed { responses, cost, factorizations } => {
                    check_count(r, Kind::Commit, responses.len(), members[r].len())?;
                    check_count(r, Kind::Commit, factorizations.len(), members[r].len())?;
                    members[r].iter().zip(responses).for_each(|(&i, c)| mirror[i].committed = c);
                    costs[r] = Some(cost);
                    reported.extend(members[r].iter().copied().zip(factorizations));
                    Ok(())
                }
                other => Err(MpiError::unexpected(r, Kind::Commit, &other)),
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
            self.link.send(r, &Command::Revert);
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

    fn distribution(&self) -> Option<Distribution> {
        Some(self.distribution_now())
    }

    fn mark_localized(&mut self, i: usize) {
        self.mirror[i].localized = true;
        match self.owners[i] {
            0 => {
                if let Ok(k) = self.local.position(i) {
                    self.local.pool.mark_localized(k);
                }
            }
            r => self.link.send(r, &Command::MarkLocalized { point: i }),
        }
    }

    fn write_rve_vtu(&mut self, i: usize, path: &Path) -> Result<(), PoolError> {
        match self.owners[i] {
            0 => {
                let k = self.local.position(i).map_err(distributed)?;
                self.local.pool.write_rve_vtu(k, path)
            }
            r => {
                let text = path.to_str().ok_or_else(|| distributed(MpiError::Path { rank: r, path: path.to_path_buf() }))?;
                self.link.send(r, &Command::WriteVtu { point: i, path: text.to_string() });
                self.link.receive(r, Kind::WriteVtu).and_then(|reply| reply.done(r, Kind::WriteVtu)).map_err(distributed)
            }
        }
    }

    fn save_states(&mut self) -> Result<Vec<PointState>, PoolError> {
        let n = self.mirror.len();
        let members = self.members.clone();
        let mut slots: Vec<Option<PointState>> = vec![None; n];
        let msgs = self.broadcast(|| Command::Save);
        let mut mine = Vec::new();
        self.round(
            Kind::Save,
            msgs,
            |l| l.pool.save_states().map(|s| mine = s),
            |_, r, reply| match reply {
                Reply::States { states } => {
                    check_count(r, Kind::Save, states.len(), members[r].len())?;
                    members[r].iter().zip(states).for_each(|(&i, s)| slots[i] = Some(s));
                    Ok(())
                }
                other => Err(MpiError::unexpected(r, Kind::Save, &other)),
            },
        )?;
        for (&i, s) in members[0].iter().zip(mine) {
            slots[i] = Some(s);
        }
        let owners = &self.owners;
        slots.into_iter().enumerate().map(|(i, s)| s.ok_or_else(|| distributed(MpiError::MissingState { rank: owners[i], kind: Kind::Save, point: i }))).collect()
    }

    fn restore_states(&mut self, states: &[PointState]) -> Result<(), PoolError> {
        let n = self.mirror.len();
        if states.len() != n {
            return Err(PoolError::StateCount { saved: states.len(), linked: n });
        }
        let members = self.members.clone();
        let msgs = self.link.workers().map(|r| Command::Restore { states: members[r].iter().map(|&i| states[i].clone()).collect() }).collect();
        let mine: Vec<PointState> = members[0].iter().map(|&i| states[i].clone()).collect();
        self.round(Kind::Restore, msgs, |l| l.pool.restore_states(&mine), |_, r, reply| reply.done(r, Kind::Restore))?;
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

    /// Source: the MPI pool's contract (moved points and rank counts stay bit-identical) and
    /// postcard's wire format (f64 as its 8 little-endian bytes, durations as whole seconds
    /// and nanoseconds). Expected: a commit reply with NaN payloads, -0.0 and subnormals and
    /// a cost of odd durations comes back with the same bits and the same durations.
    #[test]
    fn replies_round_trip_bit_exactly() {
        let bits = [0x7ff8_0000_dead_beef_u64, 0x8000_0000_0000_0000, 0x0000_0000_0000_0001];
        let v = |k: usize| Strain::new(f64::from_bits(bits[k % 3]), f64::from_bits(bits[(k + 1) % 3]), f64::from_bits(bits[(k + 2) % 3]));
        let response = BulkResponse { stress: v(0), szz: f64::from_bits(bits[1]), tangent: Tangent::from_fn(|i, j| f64::from_bits(bits[(i + j) % 3])) };
        let cost = RveCost {
            solve: Duration::new(3, 999_999_999),
            tangent: Duration::from_nanos(1),
            evaluations: 7,
            failed: Duration::new(u64::MAX, 0),
            counts: SolveCounts { newton_iterations: 11, factorizations: 5, rank_updates: 2 },
        };
        let bytes = encode(&Reply::Committed { responses: vec![response; 2], cost, factorizations: vec![5, 0] });
        let Reply::Committed { responses, cost: back, factorizations } = decode(&bytes, 1, Kind::Commit).unwrap() else { panic!("not a commit reply") };
        let all = |r: &BulkResponse| r.stress.iter().chain(r.tangent.iter()).chain([&r.szz]).map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(responses.iter().map(all).collect::<Vec<_>>(), vec![all(&response); 2]);
        assert_eq!((back, factorizations), (cost, vec![5, 0]));
    }

    /// Source: the MPI pool's contract (a malformed message is an error naming the rank, the
    /// message kind and what was expected; a reply of the wrong kind names both kinds).
    /// Setup: a save reply cut short, and an acknowledgement where states were expected.
    #[test]
    fn malformed_and_unexpected_replies_name_rank_and_kind() {
        let state = PointState {
            u: vec![1.0; 4],
            history: vec![],
            time: 0.5,
            strain: Strain::zeros(),
            committed: BulkResponse { stress: Stress::zeros(), szz: 0.0, tangent: Tangent::identity() },
            localized: false,
            linearization: None,
            lu: false,
            factored: None,
        };
        let bytes = encode(&Reply::States { states: vec![state] });
        let err = decode::<Reply>(&bytes[..bytes.len() - 3], 2, Kind::Save).err().expect("a cut reply is refused");
        assert!(matches!(err, MpiError::Malformed { rank: 2, kind: Kind::Save, .. }), "{err}");
        let text = err.to_string();
        assert!(text.starts_with("MPI rank 2:") && text.contains("save message") && text.contains("the states of its points"), "{text}");
        let err = MpiError::unexpected(3, Kind::Save, &Reply::Done);
        assert_eq!(err.to_string(), "MPI rank 3: answered the save command with an acknowledgement, expected the states of its points");
    }
}

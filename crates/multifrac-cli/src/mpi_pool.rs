//! The RVE pool spread over MPI ranks (`--features mpi`, `mpirun -n P multifrac run ...`).
//!
//! Linked point `i` lives on rank `i % P` (round-robin, so a damaging region spread along the
//! point order is shared by all ranks, rank 0 included). Every rank keeps an in-process
//! [`RvePool`] of its own points for the whole run, so each RVE computes exactly as in a
//! single-process run; only ε̄ goes out and σ̄, σ_zz, C* and error flags come back. Rank 0 owns
//! the global model and the outputs, and keeps a mirror of every point's [`PointInfo`] from the
//! committed responses the ranks return. The other ranks serve commands until rank 0 sends
//! Stop, which it does on every exit path (the [`Link`] drop), after collecting every reply
//! still owed, so no rank is left blocked.
use crate::run_config::{build_run_with, PoolSpec};
use anyhow::Result;
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::Threading;
use multifrac::codec::{ByteReader, ByteWriter};
use multifrac::material::BulkResponse;
use multifrac::model::PointPool;
use multifrac::model::SolveCounts;
use multifrac::multiscale::{LinkedPool, PointInfo, PointState, RveCost, RvePool};
use multifrac::solver::PoolError;
use multifrac::voigt::{Strain, Stress, Tangent};
use std::cell::RefCell;
use std::path::Path;
use std::process::ExitCode;
use std::rc::Rc;
use std::time::Duration;

const EVALUATE: u64 = 1;
const COMMIT: u64 = 2;
const REVERT: u64 = 3;
const MARK_LOCALIZED: u64 = 4;
const WRITE_VTU: u64 = 5;
const SAVE: u64 = 6;
const RESTORE: u64 = 7;
const STOP: u64 = 8;

const OK: u64 = 0;
const FAILED: u64 = 1;

/// Rank owning linked point `i` among `size` ranks, and its index in that rank's pool.
fn owner(i: usize, size: usize) -> (usize, usize) {
    (i % size, i / size)
}

/// Global indices of the points of `rank`, in local order.
fn owned(n: usize, rank: usize, size: usize) -> impl Iterator<Item = usize> {
    (rank..n).step_by(size)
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

    /// A worker rank's whole `run`: reads the same config, builds the RVEs of its own points,
    /// reports them to rank 0 and serves commands until Stop. Writes no outputs.
    pub fn serve(&self, config: &Path) -> Result<ExitCode> {
        let (rank, size) = (self.world.rank() as usize, self.world.size() as usize);
        let mut spec = None;
        let built = build_run_with(config, Path::new("."), false, |s| {
            spec = Some(s);
            Ok(None)
        });
        let pool = match built {
            Ok(_) => match spec {
                Some(s) => {
                    let n = s.links.len();
                    let mine = s.links.into_iter().enumerate().filter(|(i, _)| owner(*i, size).0 == rank).map(|(_, l)| l).collect();
                    RvePool::new(mine, s.coupling, s.method, s.newton, s.dt0).map(|p| Some((p, n)))
                }
                None => Ok(None),
            },
            Err(e) => Err(PoolError::Distributed(e.to_string())),
        };
        let mut ready = Writer::default();
        match &pool {
            Ok(p) => {
                ready.u64(OK);
                let infos = p.as_ref().map(|(p, _)| p.infos()).unwrap_or_default();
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
        let mut local = pool.ok().flatten().map(|(p, _)| p);
        loop {
            let (buf, _) = root.receive_vec::<u8>();
            let mut cmd = Reader::new(buf, 0);
            let tag = cmd.u64().unwrap_or(STOP);
            if tag == STOP {
                return Ok(ExitCode::SUCCESS);
            }
            // Rank 0 sends nothing but Stop to a rank whose setup failed.
            let Some(pool) = local.as_mut() else { continue };
            if let Some(reply) = serve_command(pool, tag, &mut cmd) {
                root.send(reply.bytes());
            }
        }
    }
}

/// Carries out one command on this rank's pool; the reply, if the command has one.
fn serve_command(pool: &mut RvePool, tag: u64, cmd: &mut Reader) -> Option<Writer> {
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
                pool.evaluate(&strains, dt, &mut out).map_err(|e| e.to_string())?;
                let mut w = ok();
                out.iter().for_each(|r| w.response(r));
                w.cost(&pool.rve_cost().unwrap_or_default());
                Ok::<_, String>(w)
            })()
            .unwrap_or_else(failed),
        ),
        COMMIT => Some(match pool.commit() {
            Ok(()) => {
                let mut w = ok();
                pool.infos().iter().for_each(|i| w.response(&i.committed));
                // The staggered scheme solves its RVEs while committing.
                w.cost(&pool.rve_cost().unwrap_or_default());
                w
            }
            Err(e) => failed(e.to_string()),
        }),
        REVERT => {
            pool.revert();
            None
        }
        MARK_LOCALIZED => {
            if let Ok(i) = cmd.usize() {
                if i < pool.points().len() {
                    pool.mark_localized(i);
                }
            }
            None
        }
        WRITE_VTU => Some(
            (|| {
                let i = cmd.usize()?;
                let path = cmd.str()?;
                if i >= pool.points().len() {
                    return Err(format!("no local point {i}"));
                }
                pool.write_rve_vtu(i, Path::new(&path)).map_err(|e| e.to_string())?;
                Ok(ok())
            })()
            .unwrap_or_else(failed),
        ),
        SAVE => Some(match pool.save_states() {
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
                pool.restore_states(&states).map_err(|e| e.to_string())?;
                Ok(ok())
            })()
            .unwrap_or_else(failed),
        ),
        other => Some(failed(format!("unknown command {other}"))),
    }
}

/// The distributed pool as rank 0 sees it: its own points in `local`, the rest on the other
/// ranks, and a mirror of every point's state summary.
pub struct MpiPool {
    link: Rc<Link>,
    local: RvePool,
    mirror: Vec<PointInfo>,
    /// Cumulative RVE cost of each rank's pool (index 0 unused: rank 0's is `local`'s), as
    /// its last successful evaluate or commit reply reported it. A failed reply carries none; the
    /// next successful one brings the total up to date.
    rank_costs: Vec<RveCost>,
}

impl MpiPool {
    /// Builds rank 0's points while the other ranks build theirs, then collects the virgin
    /// tangents of all points. Fails if any rank failed or disagrees on its point count.
    fn new(link: Rc<Link>, spec: PoolSpec) -> Result<MpiPool, String> {
        let (n, size) = (spec.links.len(), link.size);
        let labels: Vec<(usize, u64)> = spec.links.iter().map(|(c, l, _)| (*c, *l)).collect();
        let mine = spec.links.into_iter().enumerate().filter(|(i, _)| owner(*i, size).0 == 0).map(|(_, l)| l).collect();
        let local = RvePool::new(mine, spec.coupling, spec.method, spec.newton, spec.dt0).map_err(|e| e.to_string());
        let mut mirror: Vec<PointInfo> = Vec::with_capacity(n);
        let virgin = BulkResponse { stress: Stress::zeros(), szz: 0.0, tangent: Tangent::zeros() };
        for &(cell, label) in &labels {
            mirror.push(PointInfo { cell, label, localized: false, committed: virgin, initial_tangent: Tangent::zeros() });
        }
        let mut first_err = local.as_ref().err().cloned();
        for r in link.workers() {
            let mut m = link.receive(r);
            let got = (|| {
                m.status().map_err(|e| format!("MPI rank {r}: {e}"))?;
                let k = m.usize()?;
                let expected = owned(n, r, size).count();
                if k != expected {
                    return Err(format!("MPI rank {r} built {k} linked points, expected {expected} (did the config change while starting?)"));
                }
                for i in owned(n, r, size) {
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
        for (k, info) in local.infos().into_iter().enumerate() {
            mirror[k * size] = info;
        }
        Ok(MpiPool { link, local, mirror, rank_costs: vec![RveCost::default(); size] })
    }

    /// Sends `msgs[r - 1]` to each worker and collects the replies, reading each OK payload with
    /// `read`; `local` runs on rank 0 between the sends and the receives. The error of the
    /// lowest failing rank is returned once all replies are in.
    fn round(
        &mut self,
        msgs: Vec<Writer>,
        local: impl FnOnce(&mut RvePool) -> Result<(), PoolError>,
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
    }

    fn broadcast(&self, tag: u64) -> Vec<Writer> {
        self.link.workers().map(|_| Writer::new(tag)).collect()
    }
}

impl PointPool for MpiPool {
    fn evaluate(&mut self, strains: &[Strain], dt: f64, out: &mut [BulkResponse]) -> Result<(), PoolError> {
        let (n, size) = (self.mirror.len(), self.link.size);
        let msgs = self
            .link
            .workers()
            .map(|r| {
                let mut w = Writer::new(EVALUATE);
                w.f64(dt);
                w.u64(owned(n, r, size).count() as u64);
                owned(n, r, size).for_each(|i| w.strain(&strains[i]));
                w
            })
            .collect();
        let mut mine: Vec<BulkResponse> = owned(n, 0, size).map(|i| out[i]).collect();
        let my_strains: Vec<Strain> = owned(n, 0, size).map(|i| strains[i]).collect();
        let mut theirs = vec![Vec::new(); size];
        let mut costs = vec![None; size];
        self.round(
            msgs,
            |p| p.evaluate(&my_strains, dt, &mut mine),
            |_, r, m| {
                theirs[r] = owned(n, r, size).map(|_| m.response()).collect::<Result<Vec<_>, _>>()?;
                costs[r] = Some(m.cost()?);
                Ok(())
            },
        )?;
        self.update_rank_costs(costs);
        theirs[0] = mine;
        for (r, responses) in theirs.into_iter().enumerate() {
            for (i, resp) in owned(n, r, size).zip(responses) {
                out[i] = resp;
            }
        }
        Ok(())
    }

    fn commit(&mut self) -> Result<(), PoolError> {
        let (n, size) = (self.mirror.len(), self.link.size);
        let msgs = self.broadcast(COMMIT);
        let mut costs = vec![None; size];
        self.round(
            msgs,
            |p| p.commit(),
            |mirror, r, m| {
                for i in owned(n, r, size) {
                    mirror[i].committed = m.response()?;
                }
                costs[r] = Some(m.cost()?);
                Ok(())
            },
        )?;
        self.update_rank_costs(costs);
        for (k, info) in self.local.infos().into_iter().enumerate() {
            self.mirror[k * size].committed = info.committed;
        }
        Ok(())
    }

    fn revert(&mut self) {
        for r in self.link.workers() {
            self.link.send(r, Writer::new(REVERT), false);
        }
        self.local.revert();
    }
}

impl LinkedPool for MpiPool {
    fn infos(&self) -> Vec<PointInfo> {
        self.mirror.clone()
    }

    /// All ranks' cost: rank 0's pool plus the totals the others last reported.
    fn rve_cost(&self) -> Option<RveCost> {
        let local = self.local.rve_cost()?;
        Some(self.rank_costs.iter().skip(1).fold(local, |sum, c| sum + *c))
    }

    fn mark_localized(&mut self, i: usize) {
        self.mirror[i].localized = true;
        match owner(i, self.link.size) {
            (0, k) => self.local.mark_localized(k),
            (r, k) => {
                let mut w = Writer::new(MARK_LOCALIZED);
                w.u64(k as u64);
                self.link.send(r, w, false);
            }
        }
    }

    fn write_rve_vtu(&mut self, i: usize, path: &Path) -> Result<(), PoolError> {
        match owner(i, self.link.size) {
            (0, k) => self.local.write_rve_vtu(k, path),
            (r, k) => {
                let mut w = Writer::new(WRITE_VTU);
                w.u64(k as u64);
                w.string(&path.to_string_lossy());
                self.link.send(r, w, true);
                Ok(self.link.receive(r).status().map_err(|e| format!("MPI rank {r}: {e}"))?)
            }
        }
    }

    fn save_states(&mut self) -> Result<Vec<PointState>, PoolError> {
        let (n, size) = (self.mirror.len(), self.link.size);
        let mut slots: Vec<Option<PointState>> = vec![None; n];
        let msgs = self.broadcast(SAVE);
        let mut mine = Vec::new();
        self.round(
            msgs,
            |p| p.save_states().map(|s| mine = s),
            |_, r, m| {
                let k = m.usize()?;
                if k != owned(n, r, size).count() {
                    return Err(format!("MPI rank {r} saved {k} points"));
                }
                for i in owned(n, r, size) {
                    slots[i] = Some(m.state()?);
                }
                Ok(())
            },
        )?;
        for (i, s) in owned(n, 0, size).zip(mine) {
            slots[i] = Some(s);
        }
        slots.into_iter().enumerate().map(|(i, s)| s.ok_or_else(|| PoolError::State(format!("no saved state for linked point {i}")))).collect()
    }

    fn restore_states(&mut self, states: &[PointState]) -> Result<(), PoolError> {
        let (n, size) = (self.mirror.len(), self.link.size);
        if states.len() != n {
            return Err(PoolError::State(format!("{} saved points for {n} linked points", states.len())));
        }
        let msgs = self
            .link
            .workers()
            .map(|r| {
                let mut w = Writer::new(RESTORE);
                w.u64(owned(n, r, size).count() as u64);
                owned(n, r, size).for_each(|i| w.point_state(&states[i]));
                w
            })
            .collect();
        let mine: Vec<PointState> = owned(n, 0, size).map(|i| states[i].clone()).collect();
        self.round(msgs, |p| p.restore_states(&mine), |_, _, _| Ok(()))?;
        for (m, s) in self.mirror.iter_mut().zip(states) {
            m.committed = s.committed;
            m.localized = s.localized;
        }
        Ok(())
    }
}

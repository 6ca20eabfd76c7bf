//! One attempt of one coupling window, under each scheme: the routes that carry a field
//! from one server to the other, the explicit pass (`staggered`, `parallel`) and the
//! implicit iteration. The coupling loop ([`super::run`]) decides the window's length and
//! whether an attempt is accepted or repeated (`[coupling.adaptive]`).

use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use proto::channel::{Expect, FieldReader, FieldWriter, Stamp};
use proto::{FieldId, QoiValue, Role, StepCommand, StepResult, ToOrchestrator, ToServer};

use super::implicit;
use super::session::Session;
use crate::config::ImplicitSection;
use crate::plan::Mapper;
use crate::summary::Timing;

/// One exchange of the plan, ready to run: read the source, map, publish the target.
pub(super) struct Route {
    pub from: Role,
    pub to: Role,
    pub target: FieldId,
    pub reader: FieldReader,
    pub source_len: usize,
    pub mapper: Mapper,
    pub writer: FieldWriter,
    pub target_len: usize,
}

impl Route {
    /// Maps the source sample stamped `source` (window, iteration) and publishes it for
    /// `target` (window, iteration), stamped with the source's tick and time (the state
    /// it describes).
    fn run(&self, source: (u64, u32), target: (u64, u32)) -> Result<()> {
        let sample = self.reader.read(Expect {
            window: source.0,
            iteration: source.1,
            len: Some(self.source_len),
        })?;
        let h = *sample.user_header();
        let stamp = Stamp {
            window: target.0,
            iteration: target.1,
            tick: h.tick,
            time: h.time,
        };
        let values = sample.payload();
        self.writer
            .publish_from_fn(stamp, self.target_len, |i| self.mapper.value(values, i))?;
        Ok(())
    }

    /// The source sample of (`window`, `iteration`), mapped, with its tick and time.
    fn mapped(&self, window: u64, iteration: u32) -> Result<RouteValues> {
        let sample = self.reader.read(Expect {
            window,
            iteration,
            len: Some(self.source_len),
        })?;
        let h = *sample.user_header();
        let source = sample.payload();
        let values = (0..self.target_len)
            .map(|i| self.mapper.value(source, i))
            .collect();
        Ok((values, h.tick, h.time))
    }

    /// Publishes `values` (mapped target values) for (`window`, `iteration`), stamped
    /// with the tick and time of the state they describe.
    fn publish(
        &self,
        values: &[f64],
        window: u64,
        iteration: u32,
        tick: u64,
        time: f64,
    ) -> Result<()> {
        let stamp = Stamp {
            window,
            iteration,
            tick,
            time,
        };
        self.writer
            .publish_from_fn(stamp, self.target_len, |i| values[i])?;
        Ok(())
    }
}

/// Mapped values of one exchange with the tick and time of the state they describe.
pub(super) type RouteValues = (Vec<f64>, u64, f64);

/// The ticks of one attempt of a window and the iteration its first pass is stamped with
/// (attempts of a window never reuse a stamp).
#[derive(Debug, Clone, Copy)]
pub(super) struct Span {
    pub window: u64,
    pub start_tick: u64,
    pub end_tick: u64,
    pub tick_seconds: f64,
    pub step_timeout: Duration,
    pub first_iteration: u32,
}

/// A finished attempt: the servers' results (of the last pass), the scheme's diagnostics
/// (`coupling.*` QoIs), the implicit scheme's accepted fields into the flow, and the
/// iteration the servers' outputs are stamped with (the same for both).
pub(super) struct Stepped {
    pub results: Vec<(&'static str, StepResult)>,
    pub diagnostics: Vec<QoiValue>,
    pub accepted: Option<Vec<RouteValues>>,
    pub iteration: u32,
}

impl Stepped {
    /// The bonds the solid broke in the attempt (0 without a solid).
    pub fn broken_bonds(&self) -> u64 {
        self.solid_counter("newly_broken_bonds")
    }
    /// The bonds the solid left beyond their critical stretch for the next window to
    /// break (0 without a solid, or from a solid that does not report them).
    pub fn pending_bonds(&self) -> u64 {
        self.solid_counter("pending_broken_bonds")
    }
    fn solid_counter(&self, counter: &str) -> u64 {
        self.results
            .iter()
            .filter(|(k, _)| *k == Role::Solid.key())
            .flat_map(|(_, r)| r.counters.iter())
            .filter(|(name, _)| name == counter)
            .map(|(_, v)| *v)
            .sum()
    }
}

/// The outcome of an implicit attempt.
pub(super) enum Implicit {
    Converged(Stepped),
    /// It did not converge in `max_iterations` passes: why, and the next free iteration.
    NotConverged {
        why: String,
        next_iteration: u32,
    },
}

/// Sends `msg` to both servers and waits for each answer, checked by `ok`.
fn both(
    s: &mut Session,
    timeout: Duration,
    msg: &ToServer,
    doing: &str,
    ok: impl Fn(&ToOrchestrator) -> bool,
) -> Result<()> {
    let roles = s.roles();
    for &role in &roles {
        s.send(role, msg)?;
    }
    for &role in &roles {
        let answer = s.receive(role, timeout, doing, "coupling.step_timeout")?;
        if !ok(&answer) {
            bail!("{role} sent {answer:?} while {doing}");
        }
    }
    Ok(())
}

/// Every server of the run keeps its state at the start of `window` in memory.
pub(super) fn commit(s: &mut Session, window: u64, timeout: Duration) -> Result<()> {
    both(
        s,
        timeout,
        &ToServer::Commit,
        &format!("committing the start of window {window}"),
        |m| matches!(m, ToOrchestrator::Committed { window: w } if *w == window - 1),
    )
}

/// Every server of the run goes back to its committed start of `window`.
pub(super) fn restore(s: &mut Session, window: u64, timeout: Duration) -> Result<()> {
    both(
        s,
        timeout,
        &ToServer::Restore(proto::RestoreFrom::Committed),
        &format!("restoring the start of window {window}"),
        |m| matches!(m, ToOrchestrator::Restored { window: w } if *w == window - 1),
    )
}

/// What a server was asked before a step without waiting for its answer (the control
/// channel keeps the order, so the answer comes before the step's): the server's commit
/// or restore then overlaps with the other server's work and with the orchestrator's.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Pending {
    /// `Commit`: answered `Committed` with the window before.
    Committed,
    /// `Restore(Committed)`: answered `Restored` with the window before.
    Restored,
}

impl Pending {
    /// Sends the request to every server of the run.
    fn request(self, s: &mut Session) -> Result<()> {
        let msg = match self {
            Pending::Committed => ToServer::Commit,
            Pending::Restored => ToServer::Restore(proto::RestoreFrom::Committed),
        };
        for role in s.roles() {
            s.send(role, &msg)?;
        }
        Ok(())
    }

    /// `role`'s answer to the request for `window`.
    fn answer(self, s: &mut Session, role: Role, window: u64, timeout: Duration) -> Result<()> {
        let doing = match self {
            Pending::Committed => format!("committing the start of window {window}"),
            Pending::Restored => format!("restoring the start of window {window}"),
        };
        match (
            self,
            s.receive(role, timeout, &doing, "coupling.step_timeout")?,
        ) {
            (Pending::Committed, ToOrchestrator::Committed { window: w })
            | (Pending::Restored, ToOrchestrator::Restored { window: w })
                if w == window - 1 =>
            {
                Ok(())
            }
            (_, other) => bail!("{role} sent {other:?} while {doing}"),
        }
    }
}

pub(super) fn qois_and_compute(msg: ToOrchestrator, role: Role, window: u64) -> Result<StepResult> {
    match msg {
        ToOrchestrator::StepDone(r) if r.window == window => Ok(r),
        ToOrchestrator::StepDone(r) => {
            bail!("{role} finished window {}, expected {window}", r.window)
        }
        other => bail!("{role} sent {other:?} instead of finishing window {window}"),
    }
}

impl Span {
    fn command(&self, iteration: u32) -> StepCommand {
        StepCommand {
            window: self.window,
            iteration,
            start_tick: self.start_tick,
            end_tick: self.end_tick,
        }
    }

    /// Steps `role` through this span as `iteration` (`pending`: what it was asked
    /// before, whose answer comes first).
    #[allow(clippy::too_many_arguments)]
    fn step(
        &self,
        s: &mut Session,
        role: Role,
        iteration: u32,
        pending: Pending,
        timing: &mut Timing,
        compute_wall: &mut f64,
    ) -> Result<StepResult> {
        let t = Instant::now();
        s.send(role, &ToServer::Step(self.command(iteration)))?;
        pending.answer(s, role, self.window, self.step_timeout)?;
        let window = self.window;
        let doing = format!("stepping window {window} (iteration {iteration})");
        let result = self.finish(s, role, &doing, t, timing)?;
        *compute_wall += result.compute_seconds;
        Ok(result)
    }

    /// Waits for `role`'s answer to the step sent at `sent` and books its times.
    fn finish(
        &self,
        s: &mut Session,
        role: Role,
        doing: &str,
        sent: Instant,
        timing: &mut Timing,
    ) -> Result<StepResult> {
        let msg = s.receive(role, self.step_timeout, doing, "coupling.step_timeout")?;
        let result = qois_and_compute(msg, role, self.window)?;
        timing.add_step(role, sent.elapsed().as_secs_f64(), result.compute_seconds);
        Ok(result)
    }

    /// Sends this span's first explicit pass to `roles` ahead of [`Span::explicit`] (the
    /// pipeline of a run whose servers need nothing from the orchestrator between
    /// windows); returns what `explicit` then takes as `sent_ahead`.
    pub fn send_ahead(&self, s: &mut Session, roles: &[Role]) -> Result<(StepCommand, Instant)> {
        let command = self.command(self.first_iteration);
        let t = Instant::now();
        for &role in roles {
            s.send(role, &ToServer::Step(command))?;
        }
        Ok((command, t))
    }

    /// One explicit pass: each group of servers in turn is fed and stepped (staggered: one
    /// server per group, the solid after the flow with the flow's fields of this window;
    /// parallel: one group, both on the last window's fields, both cores at work).
    /// `outputs`: the (window, iteration) stamp of each server's newest outputs, by
    /// [`Role::wire`]. `sent_ahead`: the steps [`Span::send_ahead`] sent (one group, no
    /// route), which are then only waited for.
    #[allow(clippy::too_many_arguments)]
    pub fn explicit(
        &self,
        s: &mut Session,
        routes: &[Route],
        groups: &[Vec<Role>],
        mut outputs: [(u64, u32); 2],
        timing: &mut Timing,
        compute_wall: &mut f64,
        sent_ahead: Option<(StepCommand, Instant)>,
    ) -> Result<Stepped> {
        let (window, it) = (self.window, self.first_iteration);
        if let Some((command, _)) = &sent_ahead {
            if groups.len() != 1 || !routes.is_empty() || *command != self.command(it) {
                bail!("window {window}: a step sent ahead does not match the window's pass");
            }
        }
        let mut results = Vec::with_capacity(2);
        for group in groups {
            let t = Instant::now();
            for &role in group {
                for route in routes.iter().filter(|r| r.to == role) {
                    route
                        .run(outputs[route.from.wire() as usize], (window, it))
                        .with_context(|| format!("while feeding {role} for window {window}"))?;
                }
            }
            timing.mapping_seconds += t.elapsed().as_secs_f64();
            let t = match &sent_ahead {
                Some((_, t)) => *t,
                None => {
                    let t = Instant::now();
                    for &role in group {
                        s.send(role, &ToServer::Step(self.command(it)))?;
                    }
                    t
                }
            };
            let doing = format!("stepping window {window}");
            for &role in group {
                let result = self.finish(s, role, &doing, t, timing)?;
                results.push((role.key(), result));
            }
            // The servers of a group compute at the same time: the group's wall-clock
            // compute is its slowest server's.
            *compute_wall += results[results.len() - group.len()..]
                .iter()
                .map(|(_, r)| r.compute_seconds)
                .fold(0.0, f64::max);
            for &role in group {
                outputs[role.wire() as usize] = (window, it);
            }
        }
        Ok(Stepped {
            results,
            diagnostics: Vec::new(),
            accepted: None,
            iteration: it,
        })
    }

    /// The implicit scheme (module docs of [`implicit`]): both servers commit, then the
    /// window is passed until the fields into the flow converge. `first_guess`: the last
    /// window's accepted fields (`None`: read the solid's fields as published for the
    /// last window, iteration 0).
    #[allow(clippy::too_many_arguments)]
    pub fn implicit(
        &self,
        s: &mut Session,
        routes: &[Route],
        section: &ImplicitSection,
        timing: &mut Timing,
        compute_wall: &mut f64,
        first_guess: Option<&[RouteValues]>,
        acc: &mut implicit::Accelerator,
    ) -> Result<Implicit> {
        let (k, imp) = (self.window, section);
        let into_flow: Vec<&Route> = routes.iter().filter(|r| r.to == Role::Flow).collect();
        let into_solid: Vec<&Route> = routes.iter().filter(|r| r.to == Role::Solid).collect();
        let mut x: Vec<Vec<f64>> = match first_guess {
            Some(g) => g.iter().map(|(v, _, _)| v.clone()).collect(),
            None => into_flow
                .iter()
                .map(|r| r.mapped(k - 1, 0).map(|(v, _, _)| v))
                .collect::<Result<_>>()?,
        };
        acc.start_window();
        let mut residuals = vec![f64::INFINITY; into_flow.len()];
        for pass in 0..imp.max_iterations {
            let it = self.first_iteration + pass;
            // The first pass commits the window's start, the next ones restore it.
            let pending = if pass == 0 {
                Pending::Committed
            } else {
                Pending::Restored
            };
            pending.request(s)?;
            for (r, v) in into_flow.iter().zip(&x) {
                // The state the values describe: the end of this window.
                let time = self.end_tick as f64 * self.tick_seconds;
                r.publish(v, k, it, self.end_tick, time)?;
            }
            let flow = self.step(s, Role::Flow, it, pending, timing, compute_wall)?;
            for r in &into_solid {
                let (v, tick, time) = r
                    .mapped(k, it)
                    .with_context(|| format!("while feeding solid-server for window {k}"))?;
                r.publish(&v, k, it, tick, time)?;
            }
            let solid = self.step(s, Role::Solid, it, pending, timing, compute_wall)?;
            let new: Vec<RouteValues> = into_flow
                .iter()
                .map(|r| r.mapped(k, it))
                .collect::<Result<_>>()?;
            for (f, (xf, (nf, _, _))) in x.iter().zip(&new).enumerate() {
                residuals[f] = implicit::relative_residual(xf, nf);
            }
            tracing::debug!(
                window = k,
                iteration = it,
                ?residuals,
                update = ?acc.diagnostic(),
                "implicit iteration"
            );
            if residuals.iter().all(|r| *r <= imp.tolerance) {
                let mut diagnostics = vec![QoiValue::new("iterations", "-", f64::from(pass + 1))];
                for (r, res) in into_flow.iter().zip(&residuals) {
                    diagnostics.push(QoiValue::new(
                        format!("residual_{}", r.target.key()),
                        "-",
                        *res,
                    ));
                }
                let (name, value) = acc.diagnostic();
                diagnostics.push(QoiValue::new(name, "-", value));
                return Ok(Implicit::Converged(Stepped {
                    results: vec![(Role::Flow.key(), flow), (Role::Solid.key(), solid)],
                    diagnostics,
                    accepted: Some(new),
                    iteration: it,
                }));
            }
            let new: Vec<Vec<f64>> = new.into_iter().map(|(v, _, _)| v).collect();
            acc.update(&mut x, &new);
        }
        let worst = into_flow
            .iter()
            .zip(&residuals)
            .map(|(r, res)| format!("`{}` {res:.3e}", r.target.key()))
            .collect::<Vec<_>>()
            .join(", ");
        Ok(Implicit::NotConverged {
            why: format!(
                "window {k}: the implicit scheme did not converge in {} iterations (`coupling.implicit.max_iterations`; tolerance {:e}): relative residuals {worst}",
                imp.max_iterations,
                imp.tolerance
            ),
            next_iteration: self.first_iteration + imp.max_iterations,
        })
    }
}

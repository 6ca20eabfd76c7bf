//! Starting and watching the server processes. Children are started directly
//! (no shell), die with the orchestrator (PR_SET_PDEATHSIG), and are killed and
//! reaped when the [`Servers`] set is dropped, so no orphan outlives a run.

use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use proto::Role;

/// Why a server is no longer usable.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    #[error("cannot start {role} from {path}: {source}")]
    Spawn {
        role: Role,
        path: String,
        source: std::io::Error,
    },
    #[error("{role} (pid {pid}) exited {status}")]
    Exited {
        role: Role,
        pid: u32,
        status: String,
    },
}

/// Describes an exit status the way a user wants to read it.
pub fn describe(status: ExitStatus) -> String {
    if let Some(code) = status.code() {
        format!("with status {code}")
    } else if let Some(sig) = status.signal() {
        let name = match sig {
            libc::SIGKILL => "SIGKILL",
            libc::SIGTERM => "SIGTERM",
            libc::SIGINT => "SIGINT",
            libc::SIGSEGV => "SIGSEGV",
            libc::SIGABRT => "SIGABRT",
            libc::SIGBUS => "SIGBUS",
            _ => "a signal",
        };
        format!("killed by signal {sig} ({name})")
    } else {
        format!("with {status}")
    }
}

struct Server {
    role: Role,
    child: Child,
}

/// The running servers of one run.
#[derive(Default)]
pub struct Servers {
    servers: Vec<Server>,
}

impl Servers {
    /// Starts `exe args... --run-id RUN_ID` as `role`. Its stdout and stderr are
    /// the orchestrator's, so its logs reach the user.
    pub fn spawn(
        &mut self,
        role: Role,
        exe: &Path,
        args: &[String],
        run_id: &str,
    ) -> Result<u32, LaunchError> {
        let mut cmd = Command::new(exe);
        cmd.arg("serve")
            .arg("--run-id")
            .arg(run_id)
            .args(args)
            .stdin(Stdio::null());
        // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec.
        unsafe {
            cmd.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = cmd.spawn().map_err(|source| LaunchError::Spawn {
            role,
            path: exe.display().to_string(),
            source,
        })?;
        let pid = child.id();
        tracing::debug!(%role, pid, "started");
        self.servers.push(Server { role, child });
        Ok(pid)
    }

    /// Fails if any server has exited, except those in `done` (they said goodbye).
    pub fn check_alive(&mut self, done: &[Role]) -> Result<(), LaunchError> {
        for s in self.servers.iter_mut().filter(|s| !done.contains(&s.role)) {
            if let Ok(Some(status)) = s.child.try_wait() {
                return Err(LaunchError::Exited {
                    role: s.role,
                    pid: s.child.id(),
                    status: describe(status),
                });
            }
        }
        Ok(())
    }

    /// Waits up to `grace` for every server to exit by itself, then kills the rest.
    /// Returns the servers that had to be killed.
    pub fn finish(&mut self, grace: Duration) -> Vec<Role> {
        let deadline = Instant::now() + grace;
        let mut killed = Vec::new();
        for s in &mut self.servers {
            loop {
                match s.child.try_wait() {
                    Ok(Some(_)) => break,
                    Ok(None) if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(10))
                    }
                    _ => {
                        let _ = s.child.kill();
                        let _ = s.child.wait();
                        killed.push(s.role);
                        break;
                    }
                }
            }
        }
        self.servers.clear();
        killed
    }
}

impl Drop for Servers {
    fn drop(&mut self) {
        for s in &mut self.servers {
            let _ = s.child.kill();
            let _ = s.child.wait();
        }
    }
}

//! The child processes of the stack: the command that starts one ([`ProcessCommand`]), and
//! starting, watching and stopping it ([`ChildProcess`]).

use anyhow::Context;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// How a child process is started: the program, its arguments and the environment it gets
/// besides the supervisor's own. Our processes and a user's controller (`--controller-cmd`)
/// are both started, and restarted, from one of these.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProcessCommand {
    pub program: PathBuf,
    pub args: Vec<String>,
    /// The `argv[0]` it sees: the role for our processes (so `ps` shows it), the program as
    /// given for a user's (an interpreter finds its installation through `argv[0]`).
    pub arg0: Option<String>,
    pub env: Vec<(&'static str, String)>,
}

impl ProcessCommand {
    /// A user's program and its arguments, as `--controller-cmd` split them.
    pub fn foreign(argv: &[String]) -> anyhow::Result<Self> {
        let (program, args) = argv
            .split_first()
            .context("a controller command needs a program")?;
        Ok(Self {
            program: PathBuf::from(program),
            args: args.to_vec(),
            arg0: None,
            env: Vec::new(),
        })
    }

    /// The same command with these variables in its environment.
    pub fn with_env(mut self, env: Vec<(&'static str, String)>) -> Self {
        self.env = env;
        self
    }
}

/// The command that runs one of the stack's processes with `args`: the running supervisor
/// itself with the hidden subcommand `role`, so `cargo run -p supervisor` needs nothing else
/// built and the three processes always come from the same build.
pub fn process_command(role: &str, args: Vec<String>) -> anyhow::Result<ProcessCommand> {
    let exe = std::env::current_exe().context("cannot locate the supervisor's own executable")?;
    let mut argv = Vec::with_capacity(args.len() + 1);
    argv.push(role.to_string());
    argv.extend(args);
    Ok(ProcessCommand {
        program: exe,
        args: argv,
        arg0: Some(role.to_string()),
        env: Vec::new(),
    })
}

/// The binary `name` next to the running supervisor (cargo puts all of a workspace's binaries
/// in one folder), or on PATH.
pub fn sibling_binary(name: &str) -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate the supervisor's own executable")?;
    let dir = exe
        .parent()
        .context("the supervisor's executable has no folder")?;
    let candidate = dir.join(name);
    if candidate.exists() {
        return Ok(candidate);
    }
    // Test binaries live one level deeper (target/<profile>/deps).
    if let Some(parent) = dir.parent() {
        let candidate = parent.join(name);
        if candidate.exists() {
            return Ok(candidate);
        }
    }
    Ok(PathBuf::from(name))
}

/// A child process of the stack.
#[derive(Debug)]
pub struct ChildProcess {
    pub name: &'static str,
    child: Child,
    status: Option<ExitStatus>,
}

impl ChildProcess {
    /// Starts `command` directly (no shell: the child is the process the supervisor watches
    /// and signals); the child receives SIGTERM when the supervisor dies.
    pub fn spawn(name: &'static str, command: &ProcessCommand) -> anyhow::Result<Self> {
        let program = &command.program;
        let mut process = Command::new(program);
        process
            .args(&command.args)
            .envs(command.env.iter().map(|(k, v)| (k, v)))
            .stdin(Stdio::null());
        if let Some(arg0) = &command.arg0 {
            process.arg0(arg0);
        }
        // SAFETY: the closure runs in the forked child before exec, where only async-signal-safe
        // calls are sound: it makes one prctl(PR_SET_PDEATHSIG) system call and neither
        // allocates nor takes a lock.
        unsafe {
            process.pre_exec(|| {
                ipc::os::realtime::die_with_parent(Signal::SIGTERM);
                Ok(())
            });
        }
        let child = process
            .spawn()
            .with_context(|| format!("cannot start {name} ({})", program.display()))?;
        Ok(Self {
            name,
            child,
            status: None,
        })
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The exit status once the child has ended (non-blocking).
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    /// Waits up to `timeout` for the child to end by itself.
    pub fn wait_for(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Some(status) = self.poll() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        self.poll()
    }

    /// Sends `signal` to the child unless it has been seen to end (its pid may be reused).
    pub fn signal(&self, signal: Signal) {
        if self.status.is_none() {
            let _ = kill(Pid::from_raw(self.child.id() as i32), signal);
        }
    }

    /// SIGTERM, then SIGKILL after `grace`.
    pub fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        if self.poll().is_some() {
            return self.status;
        }
        self.signal(Signal::SIGTERM);
        if self.wait_for(grace).is_none() {
            self.signal(Signal::SIGKILL);
            self.wait_for(Duration::from_secs(2));
        }
        self.status
    }
}

impl Drop for ChildProcess {
    fn drop(&mut self) {
        self.stop(Duration::from_millis(500));
    }
}

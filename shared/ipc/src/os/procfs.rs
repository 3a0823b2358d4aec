//! Who a process is, from /proc: its parent and its program. The ports' provenance checks
//! ([`crate::PublisherRule`]) ask this when a sample from an unknown publisher arrives,
//! which can happen inside a loop, so nothing here allocates: paths and contents go through
//! fixed buffers and raw system calls.

use std::io::Write;

/// Enough for `/proc/<pid>/stat` of any pid: the fields up to the parent pid.
const STAT_LEN: usize = 512;
/// Linux's PATH_MAX.
const EXE_LEN: usize = 4096;

/// `/proc/<pid>/<leaf>` as a NUL-terminated path in `buf`.
fn proc_path<'a>(buf: &'a mut [u8; 64], pid: i32, leaf: &str) -> Option<&'a std::ffi::CStr> {
    let mut cursor = std::io::Cursor::new(&mut buf[..]);
    write!(cursor, "/proc/{pid}/{leaf}\0").ok()?;
    let len = cursor.position() as usize;
    std::ffi::CStr::from_bytes_with_nul(&buf[..len]).ok()
}

/// The parent of `pid`, or `None` if it is gone (or /proc is unreadable).
pub fn parent_pid(pid: i32) -> Option<i32> {
    let mut path = [0u8; 64];
    let path = proc_path(&mut path, pid, "stat")?;
    let mut stat = [0u8; STAT_LEN];
    // SAFETY: `path` is NUL-terminated; `stat` is a valid buffer of its length; the fd is closed
    // before returning.
    let n = unsafe {
        let fd = libc::open(path.as_ptr(), libc::O_RDONLY | libc::O_CLOEXEC);
        if fd < 0 {
            return None;
        }
        let n = libc::read(fd, stat.as_mut_ptr().cast(), stat.len());
        libc::close(fd);
        n
    };
    parent_in_stat(stat.get(..usize::try_from(n).ok()?)?)
}

/// Field 4 of a stat line: `pid (comm) state ppid ...`. The command may hold spaces and
/// parentheses, so the fields are counted from the *last* `)`.
fn parent_in_stat(stat: &[u8]) -> Option<i32> {
    let close = stat.iter().rposition(|&b| b == b')')?;
    let mut fields = stat[close + 1..]
        .split(|&b| b == b' ')
        .filter(|f| !f.is_empty());
    let _state = fields.next()?;
    std::str::from_utf8(fields.next()?).ok()?.parse().ok()
}

/// Whether `a` and `b` run the same program (their /proc/<pid>/exe resolve to one path).
pub fn same_program(a: i32, b: i32) -> bool {
    let mut exe_a = [0u8; EXE_LEN];
    let mut exe_b = [0u8; EXE_LEN];
    match (program_of(a, &mut exe_a), program_of(b, &mut exe_b)) {
        (Some(a), Some(b)) => a == b,
        _ => false,
    }
}

/// The path of `pid`'s executable, read into `buf`.
fn program_of(pid: i32, buf: &mut [u8; EXE_LEN]) -> Option<&[u8]> {
    let mut path = [0u8; 64];
    let path = proc_path(&mut path, pid, "exe")?;
    // SAFETY: `path` is NUL-terminated and `buf` a valid buffer of its length.
    let n = unsafe { libc::readlink(path.as_ptr(), buf.as_mut_ptr().cast(), buf.len()) };
    let n = usize::try_from(n).ok().filter(|&n| n < buf.len())?;
    Some(&buf[..n])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stat_line_gives_its_parent_even_with_a_hostile_command_name() {
        assert_eq!(parent_in_stat(b"42 (sh) S 7 42 42 0"), Some(7));
        assert_eq!(parent_in_stat(b"42 (a) b) (c) R 1234 1 1"), Some(1234));
        assert_eq!(parent_in_stat(b"42 (x"), None);
    }

    #[test]
    fn this_process_has_its_parent_and_runs_its_own_program() {
        let me = std::process::id() as i32;
        let parent = std::os::unix::process::parent_id() as i32;
        assert_eq!(parent_pid(me), Some(parent));
        assert!(same_program(me, me));
        assert!(
            !same_program(me, parent),
            "the test harness's parent is cargo or a shell"
        );
        assert_eq!(parent_pid(i32::MAX), None);
    }
}

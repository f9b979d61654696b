//! The network an engine sees: Open MPI's transports on loopback and shared memory, and a
//! private network namespace that holds only loopback for every mpirun.

use super::*;

/// Open MPI settings given to every process started here: byte transports self (same rank)
/// and vader (shared memory) only, so the ranks open no TCP listener (without this each rank
/// listens on 0.0.0.0 and [::], ports 1024 upward), and the out-of-band channel on `lo`.
/// Open MPI 4.1.4's out-of-band listener binds to 0.0.0.0 and [::] whatever its interface
/// settings say, which is why an MPI run also gets its own network namespace
/// ([`Network::LoopbackOnly`]).
pub const MPI_LOOPBACK_ENV: &[(&str, &str)] = &[
    ("OMPI_MCA_btl", "self,vader"),
    ("OMPI_MCA_btl_tcp_if_include", "lo"),
    ("OMPI_MCA_oob_tcp_if_include", "lo"),
];

/// The network an engine's processes see.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Network {
    /// The machine's network (an engine that opens no socket: YADE's library, one LIGGGHTS).
    Host,
    /// A new network namespace whose only interface is loopback (up): whatever the engine
    /// binds, even 0.0.0.0 and [::], is reachable from this machine only. For every `mpirun`.
    /// Needs user namespaces (or root); where the kernel refuses them the run falls back to
    /// the host network with [`MPI_LOOPBACK_ENV`] only, and says so on stderr and in
    /// `RunResult.outside.loopback_namespace` (false).
    LoopbackOnly,
}

/// Enters a new network namespace whose only interface, loopback, is up. Runs in the child
/// between fork and exec, so it only makes system calls (no allocation): `maps` holds the
/// prepared uid_map and gid_map lines, mapping this user onto itself in a new user namespace
/// (which an unprivileged user may create); root without user namespaces gets a network
/// namespace alone.
pub(super) fn enter_loopback_namespace(maps: &(Vec<u8>, Vec<u8>)) -> std::io::Result<()> {
    /// `struct ifreq`: the interface name and, for SIOC[GS]IFFLAGS, the flags (40 bytes).
    #[repr(C)]
    struct IfReq {
        name: [u8; 16],
        flags: libc::c_short,
        _rest: [u8; 22],
    }
    const SIOCGIFFLAGS: libc::c_ulong = 0x8913;
    const SIOCSIFFLAGS: libc::c_ulong = 0x8914;
    fn check(r: libc::c_int) -> std::io::Result<()> {
        if r < 0 {
            Err(std::io::Error::last_os_error())
        } else {
            Ok(())
        }
    }
    /// Writes `bytes` to the NUL-terminated `path`.
    fn write_file(path: &[u8], bytes: &[u8]) -> std::io::Result<()> {
        // SAFETY: path is NUL-terminated; bytes is a live slice; the fd is closed on every path.
        unsafe {
            let fd = libc::open(path.as_ptr().cast(), libc::O_WRONLY | libc::O_CLOEXEC);
            check(fd)?;
            let n = libc::write(fd, bytes.as_ptr().cast(), bytes.len());
            libc::close(fd);
            if n != bytes.len() as isize {
                return Err(std::io::Error::last_os_error());
            }
        }
        Ok(())
    }
    // SAFETY: unshare, socket, ioctl and close are system calls on values owned here.
    unsafe {
        if libc::unshare(libc::CLONE_NEWUSER | libc::CLONE_NEWNET) == 0 {
            write_file(b"/proc/self/setgroups\0", b"deny")?;
            write_file(b"/proc/self/uid_map\0", &maps.0)?;
            write_file(b"/proc/self/gid_map\0", &maps.1)?;
        } else {
            check(libc::unshare(libc::CLONE_NEWNET))?;
        }
        let fd = libc::socket(libc::AF_INET, libc::SOCK_DGRAM | libc::SOCK_CLOEXEC, 0);
        check(fd)?;
        let mut req = IfReq {
            name: [0; 16],
            flags: 0,
            _rest: [0; 22],
        };
        req.name[..2].copy_from_slice(b"lo");
        let up = check(libc::ioctl(fd, SIOCGIFFLAGS, &mut req)).and_then(|()| {
            req.flags |= libc::IFF_UP as libc::c_short;
            check(libc::ioctl(fd, SIOCSIFFLAGS, &req))
        });
        libc::close(fd);
        up
    }
}

/// The uid_map and gid_map lines that map this user onto itself.
pub(super) fn id_maps() -> (Vec<u8>, Vec<u8>) {
    // SAFETY: getuid and getgid cannot fail.
    let (uid, gid) = unsafe { (libc::getuid(), libc::getgid()) };
    (
        format!("{uid} {uid} 1").into_bytes(),
        format!("{gid} {gid} 1").into_bytes(),
    )
}

/// Whether this system lets a child enter a loopback-only network namespace: tried once, with
/// `/bin/sh -c 'exit 0'`, and remembered.
pub fn loopback_namespace() -> std::result::Result<(), String> {
    static PROBE: std::sync::OnceLock<std::result::Result<(), String>> = std::sync::OnceLock::new();
    PROBE
        .get_or_init(|| {
            use std::os::unix::process::CommandExt;
            let maps = id_maps();
            let mut probe = Command::new("/bin/sh");
            probe
                .args(["-c", "exit 0"])
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null());
            // SAFETY: the closure only makes system calls on memory prepared before the fork.
            unsafe {
                probe.pre_exec(move || enter_loopback_namespace(&maps));
            }
            match probe.status() {
                Ok(s) if s.success() => Ok(()),
                Ok(s) => Err(format!("the probe ended with {s}")),
                Err(e) => Err(e.to_string()),
            }
        })
        .clone()
}

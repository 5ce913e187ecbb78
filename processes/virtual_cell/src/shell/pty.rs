//! Pseudo-terminal pairs, their stable symlinks, and waiting on the master side.

use std::io;
use std::os::fd::{AsRawFd, FromRawFd, IntoRawFd, OwnedFd};

use serialport::SerialPort as _;
use std::path::{Path, PathBuf};

use serialport::TTYPort;

/// The cell's side of one pseudo-terminal pair. The slave side (`/dev/pts/N`) is closed right
/// after the pair is made (in raw mode), so the master reads EIO until a driver opens it.
#[derive(Debug)]
pub struct Pty {
    /// The master side. Read and written with plain `read(2)` / `write(2)`: serialport's own
    /// `write` first polls for POLLOUT with its port timeout, and a pty master can withhold
    /// POLLOUT for tens of ms while the slave's reader is slow, which would hold every later
    /// reply back.
    master: OwnedFd,
    slave: PathBuf,
}

/// What [`Pty::wait`] saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Readiness {
    /// Bytes to read.
    Readable,
    /// No slave is open (hang-up): nobody is there to talk to.
    NoPeer,
    /// The time ran out.
    Timeout,
}

impl Pty {
    /// Opens a new pair (raw mode on the slave side, which is then closed).
    pub fn open() -> io::Result<Self> {
        let (master, slave) = TTYPort::pair().map_err(io::Error::other)?;
        let name = slave
            .name()
            .ok_or_else(|| io::Error::other("the pseudo-terminal's slave has no name"))?;
        drop(slave);
        // SAFETY: `into_raw_fd` hands over the master's descriptor, which nothing else owns.
        let master = unsafe { OwnedFd::from_raw_fd(master.into_raw_fd()) };
        Ok(Self {
            master,
            slave: PathBuf::from(name),
        })
    }

    /// The slave device, `/dev/pts/N`.
    pub fn slave_path(&self) -> &Path {
        &self.slave
    }

    /// Waits until bytes arrive, no slave is open, or `timeout_ns` passes (ns resolution).
    pub fn wait(&self, timeout_ns: u64) -> io::Result<Readiness> {
        let mut fd = libc::pollfd {
            fd: self.master.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: libc::time_t::try_from(timeout_ns / 1_000_000_000).unwrap_or(libc::time_t::MAX),
            // Below 1e9: fits every c_long.
            tv_nsec: (timeout_ns % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: `fd` is one valid pollfd that outlives the call; `ts` likewise; a null sigmask
        // leaves the signal mask alone.
        let rc = unsafe { libc::ppoll(&mut fd, 1, &ts, std::ptr::null()) };
        if rc < 0 {
            let e = io::Error::last_os_error();
            return if e.kind() == io::ErrorKind::Interrupted {
                Ok(Readiness::Timeout)
            } else {
                Err(e)
            };
        }
        Ok(if fd.revents & libc::POLLIN != 0 {
            Readiness::Readable
        } else if fd.revents & (libc::POLLHUP | libc::POLLERR) != 0 {
            Readiness::NoPeer
        } else {
            Readiness::Timeout
        })
    }

    /// Reads what is there (call after [`wait`](Self::wait) said readable); `Ok(0)` when the
    /// slave side closed (EIO on a pty master).
    pub fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            // SAFETY: `buf` is valid for writes of `buf.len()` bytes for the call.
            let n =
                unsafe { libc::read(self.master.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
            if n >= 0 {
                return Ok(usize::try_from(n).unwrap_or(0));
            }
            let e = io::Error::last_os_error();
            match e.raw_os_error() {
                Some(libc::EINTR) => continue,
                Some(libc::EIO) => return Ok(0),
                _ => return Err(e),
            }
        }
    }

    /// Writes all of `bytes` to the slave side.
    pub fn write_all(&mut self, mut bytes: &[u8]) -> io::Result<()> {
        while !bytes.is_empty() {
            // SAFETY: `bytes` is valid for reads of `bytes.len()` bytes for the call.
            let n =
                unsafe { libc::write(self.master.as_raw_fd(), bytes.as_ptr().cast(), bytes.len()) };
            if n < 0 {
                let e = io::Error::last_os_error();
                if e.raw_os_error() == Some(libc::EINTR) {
                    continue;
                }
                return Err(e);
            }
            bytes = bytes
                .get(usize::try_from(n).unwrap_or(0)..)
                .unwrap_or_default();
        }
        Ok(())
    }
}

/// Points the symlink `link` at `target` atomically (a temporary link renamed over it), so a
/// driver opening `link` never finds it missing.
pub fn point_symlink(link: &Path, target: &Path) -> io::Result<()> {
    let mut tmp = link.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    match std::fs::remove_file(&tmp) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        Err(e) => return Err(e),
    }
    std::os::unix::fs::symlink(target, &tmp)?;
    std::fs::rename(&tmp, link)
}

/// Opens and closes of a device node, seen through inotify: how the cell notices a driver
/// opening the gripper port, even when it closes and reopens it within microseconds (a pty
/// master's hang-up would be gone by the time a thread looks).
#[derive(Debug)]
pub struct OpenWatch {
    fd: std::os::fd::OwnedFd,
    /// Open file descriptions of the node, as counted from the events.
    opened: u32,
}

/// What [`OpenWatch::drain`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OpenEvents {
    /// Some open found the node closed (an Arduino resets on it, DTR permitting).
    pub fresh_open: bool,
    /// Some close left the node with no opener before the first fresh open (or with none).
    pub closed_before_open: bool,
    /// Some close left the node with no opener after a fresh open (an opener that came and
    /// went within one drain).
    pub closed_after_open: bool,
    /// Whether any opener remains.
    pub open_now: bool,
}

impl OpenWatch {
    /// Watches `path` (a device node) for opens and closes.
    pub fn new(path: &Path) -> io::Result<Self> {
        use std::os::unix::ffi::OsStrExt as _;
        // SAFETY: flags only.
        let raw = unsafe { libc::inotify_init1(libc::IN_NONBLOCK | libc::IN_CLOEXEC) };
        if raw < 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: `raw` is a new descriptor that nothing else owns.
        let fd = unsafe { std::os::fd::OwnedFd::from_raw_fd(raw) };
        let c_path = std::ffi::CString::new(path.as_os_str().as_bytes())
            .map_err(|_| io::Error::other("device path contains a NUL byte"))?;
        let mask = libc::IN_OPEN | libc::IN_CLOSE_WRITE | libc::IN_CLOSE_NOWRITE;
        // SAFETY: `fd` is an inotify descriptor, `c_path` a valid C string for the call.
        let wd = unsafe { libc::inotify_add_watch(fd.as_raw_fd(), c_path.as_ptr(), mask) };
        if wd < 0 {
            return Err(io::Error::last_os_error());
        }
        Ok(Self { fd, opened: 0 })
    }

    /// The inotify descriptor, for `poll`.
    pub fn raw_fd(&self) -> std::os::fd::RawFd {
        self.fd.as_raw_fd()
    }

    /// Reads the pending events (never blocks).
    pub fn drain(&mut self) -> io::Result<OpenEvents> {
        let mut events = OpenEvents::default();
        let mut buf = [0u8; 4096];
        loop {
            // SAFETY: `buf` is valid for `buf.len()` bytes for the call.
            let n = unsafe { libc::read(self.fd.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) };
            if n < 0 {
                let e = io::Error::last_os_error();
                if e.kind() == io::ErrorKind::WouldBlock {
                    break;
                }
                return Err(e);
            }
            let n = usize::try_from(n).unwrap_or(0);
            if n == 0 {
                break;
            }
            let mut at = 0;
            // struct inotify_event { int wd; uint32_t mask; uint32_t cookie; uint32_t len; name }
            while let Some(head) = buf.get(at..at + 16) {
                let word = |i: usize| {
                    head.get(i..i + 4)
                        .and_then(|b| <[u8; 4]>::try_from(b).ok())
                        .map_or(0, u32::from_ne_bytes)
                };
                let mask = word(4);
                let len = usize::try_from(word(12)).unwrap_or(0);
                if mask & libc::IN_OPEN != 0 {
                    if self.opened == 0 {
                        events.fresh_open = true;
                    }
                    self.opened = self.opened.saturating_add(1);
                }
                if mask & (libc::IN_CLOSE_WRITE | libc::IN_CLOSE_NOWRITE) != 0 {
                    if self.opened == 1 {
                        if events.fresh_open {
                            events.closed_after_open = true;
                        } else {
                            events.closed_before_open = true;
                        }
                    }
                    self.opened = self.opened.saturating_sub(1);
                }
                at += 16 + len;
                if at >= n {
                    break;
                }
            }
        }
        events.open_now = self.opened > 0;
        Ok(events)
    }
}

/// Waits on several descriptors for input, `timeout_ns` at most; returns each one's revents.
pub fn poll_fds<const N: usize>(
    fds: [std::os::fd::RawFd; N],
    timeout_ns: u64,
) -> io::Result<[i16; N]> {
    let mut pfds = fds.map(|fd| libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    });
    let ts = libc::timespec {
        tv_sec: libc::time_t::try_from(timeout_ns / 1_000_000_000).unwrap_or(libc::time_t::MAX),
        // Below 1e9: fits every c_long.
        tv_nsec: (timeout_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: `pfds` holds N valid pollfds for the call; `ts` outlives it; null sigmask.
    let rc = unsafe { libc::ppoll(pfds.as_mut_ptr(), N as libc::nfds_t, &ts, std::ptr::null()) };
    if rc < 0 {
        let e = io::Error::last_os_error();
        if e.kind() != io::ErrorKind::Interrupted {
            return Err(e);
        }
    }
    Ok(pfds.map(|p| p.revents))
}

impl Pty {
    /// The master's descriptor, for `poll`.
    pub fn raw_fd(&self) -> std::os::fd::RawFd {
        self.master.as_raw_fd()
    }

    /// Whether the slave's termios has HUPCL set (hang up, which drops DTR on a real port, on
    /// the last close). Termios calls on a pty master act on its slave's termios, which Linux
    /// keeps across the slave's closes and opens while the master stays open: read between a
    /// close and the next open, it is what the closer left.
    pub fn hupcl(&self) -> io::Result<bool> {
        Ok(self.termios()?.c_cflag & libc::HUPCL != 0)
    }

    /// Sets or clears HUPCL on the slave's termios. A pty slave starts without it, where a USB
    /// serial port starts with it; the gripper's pty sets it so that a driver that leaves the
    /// port as it found it sees the real port's behaviour.
    pub fn set_hupcl(&self, on: bool) -> io::Result<()> {
        let mut termios = self.termios()?;
        if on {
            termios.c_cflag |= libc::HUPCL;
        } else {
            termios.c_cflag &= !libc::HUPCL;
        }
        // SAFETY: the master's descriptor is open for the call; `termios` is a valid termios.
        if unsafe { libc::tcsetattr(self.master.as_raw_fd(), libc::TCSANOW, &termios) } < 0 {
            return Err(io::Error::last_os_error());
        }
        Ok(())
    }

    fn termios(&self) -> io::Result<libc::termios> {
        let mut termios = std::mem::MaybeUninit::<libc::termios>::uninit();
        // SAFETY: the master's descriptor is open for the call; `termios` has room for one.
        if unsafe { libc::tcgetattr(self.master.as_raw_fd(), termios.as_mut_ptr()) } < 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: tcgetattr succeeded, so it filled the struct.
        Ok(unsafe { termios.assume_init() })
    }
}

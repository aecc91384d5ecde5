"""A headless Chromium for tests that look at pages (Playwright drives it).

chromium() finds /usr/bin/chromium; when it is missing and this process is
root on a machine with apt-get, it installs Debian's `chromium` package
once (under a file lock in /tmp, so parallel pytest-xdist workers wait for
one install instead of each starting their own). It returns
(path, None) or (None, reason): tests skip with the reason.
launch() starts it with Playwright: a context manager yielding the browser.
"""
import contextlib
import fcntl
import os
import shutil
import subprocess

CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser")
LOCK = "/tmp/ridgelink-chromium-install.lock"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]

_found = None   # (path, reason) once looked for, in this process


def _present():
    for p in CANDIDATES:
        if os.path.isfile(p) and os.access(p, os.X_OK):
            return p
    return None


def _apt(*args, timeout=900):
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    return subprocess.run(["apt-get"] + list(args), env=env, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, timeout=timeout)


def _install():
    """Install Debian's chromium; None or why not."""
    try:
        p = _apt("install", "-y", "--no-install-recommends", "chromium")
        if p.returncode != 0 and ("Unable to locate package" in p.stdout
                                  or "has no installation candidate" in p.stdout
                                  or "Failed to fetch" in p.stdout):
            # missing or stale package lists: fetch them, once, and try again
            u = _apt("update")
            if u.returncode != 0:
                return "apt-get update failed: %s" % u.stdout.strip()[-300:]
            p = _apt("install", "-y", "--no-install-recommends", "chromium")
    except (OSError, subprocess.TimeoutExpired) as e:
        return "apt-get install chromium: %s" % e
    if p.returncode != 0:
        return "apt-get install chromium failed: %s" % p.stdout.strip()[-300:]
    return None


def chromium():
    """(path, None) of a Chromium executable, or (None, reason)."""
    global _found
    if _found is not None:
        return _found
    path = _present()
    if path:
        _found = (path, None)
        return _found
    if os.geteuid() != 0:
        _found = (None, "no /usr/bin/chromium and not root to install it")
        return _found
    if shutil.which("apt-get") is None:
        _found = (None, "no /usr/bin/chromium and no apt-get to install it")
        return _found
    with open(LOCK, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)     # another worker may be installing it
        try:
            path = _present()
            why = None if path else _install()
            path = _present()
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    if path:
        _found = (path, None)
    else:
        _found = (None, why or "apt-get installed chromium but there is no /usr/bin/chromium")
    return _found


@contextlib.contextmanager
def launch():
    """The Playwright browser (headless Chromium); pytest.skip when there is none."""
    import pytest
    path, why = chromium()
    if path is None:
        pytest.skip(why)
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as e:
        pytest.skip("playwright: %s" % e)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=path, headless=True, args=ARGS)
        try:
            yield browser
        finally:
            browser.close()

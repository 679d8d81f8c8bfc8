//! A small Chrome DevTools Protocol client over `--remote-debugging-pipe` (the browser reads
//! commands on fd 3 and writes answers on fd 4, each a JSON message ended by NUL): headless
//! Chromium driven from the tests as a user drives it, with no websocket or node.

use std::io::{Read, Write};
use std::os::fd::{AsRawFd, OwnedFd};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::sync::mpsc;
use std::time::Duration;

use serde_json::{Value, json};

/// A running headless Chromium and one page attached in flat mode.
pub struct Browser {
    child: std::process::Child,
    to: std::fs::File,
    from: mpsc::Receiver<Value>,
    next_id: u64,
    session: String,
}

fn pipe() -> (OwnedFd, OwnedFd) {
    let (r, w) = std::io::pipe().expect("a pipe");
    (r.into(), w.into())
}

impl Browser {
    /// Starts Chromium (its profile under `dir`) with a `width × height` page.
    pub fn start(dir: &Path, width: u32, height: u32) -> Browser {
        let (cmd_r, cmd_w) = pipe();
        let (ans_r, ans_w) = pipe();
        let (r3, w4) = (cmd_r.as_raw_fd(), ans_w.as_raw_fd());
        let mut c = std::process::Command::new(super::chromium());
        c.args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--remote-debugging-pipe",
            "--hide-scrollbars",
        ])
        .arg(format!(
            "--user-data-dir={}",
            dir.join("cdp-profile").display()
        ))
        .arg(format!("--window-size={width},{height}"))
        .arg("about:blank")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(dir.join("chromium.log")).expect("a log file"));
        // SAFETY: dup2 is async-signal-safe; the child's fds 3 and 4 become the pipes' ends
        unsafe {
            c.pre_exec(move || {
                // through fds above 4 first, so neither end is overwritten by the other's
                // dup2; the new fds 3 and 4 do not close on exec
                let (a, b) = (
                    libc::fcntl(r3, libc::F_DUPFD, 10),
                    libc::fcntl(w4, libc::F_DUPFD, 10),
                );
                if a < 0 || b < 0 || libc::dup2(a, 3) < 0 || libc::dup2(b, 4) < 0 {
                    return Err(std::io::Error::last_os_error());
                }
                libc::close(a);
                libc::close(b);
                Ok(())
            });
        }
        let child = c.spawn().expect("chromium starts");
        drop((cmd_r, ans_w));
        let (tx, rx) = mpsc::channel();
        let mut ans = std::fs::File::from(ans_r);
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            let mut chunk = [0u8; 1 << 16];
            loop {
                let n = match ans.read(&mut chunk) {
                    Ok(0) | Err(_) => return,
                    Ok(n) => n,
                };
                buf.extend_from_slice(&chunk[..n]);
                while let Some(end) = buf.iter().position(|&b| b == 0) {
                    let msg: Vec<u8> = buf.drain(..=end).collect();
                    if let Ok(v) = serde_json::from_slice(&msg[..msg.len() - 1])
                        && tx.send(v).is_err()
                    {
                        return;
                    }
                }
            }
        });
        let mut b = Browser {
            child,
            to: std::fs::File::from(cmd_w),
            from: rx,
            next_id: 0,
            session: String::new(),
        };
        let t = b.call("Target.createTarget", json!({ "url": "about:blank" }));
        let target = t["targetId"].as_str().expect("a target").to_string();
        let s = b.call(
            "Target.attachToTarget",
            json!({ "targetId": target, "flatten": true }),
        );
        b.session = s["sessionId"].as_str().expect("a session").to_string();
        b.page("Page.enable", json!({}));
        b.page("Runtime.enable", json!({}));
        b.page(
            "Emulation.setDeviceMetricsOverride",
            json!({ "width": width, "height": height, "deviceScaleFactor": 1, "mobile": false }),
        );
        b
    }

    fn send(&mut self, method: &str, params: Value, session: Option<String>) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        let mut m = json!({ "id": id, "method": method, "params": params });
        if let Some(s) = session {
            m["sessionId"] = s.into();
        }
        let mut bytes = serde_json::to_vec(&m).unwrap();
        bytes.push(0);
        self.to
            .write_all(&bytes)
            .expect("the browser reads its pipe");
        loop {
            let v = self
                .from
                .recv_timeout(Duration::from_secs(120))
                .unwrap_or_else(|_| panic!("no answer to {method} in 120 s"));
            if v["id"] == id {
                if let Some(e) = v.get("error") {
                    panic!("{method}: {e}");
                }
                return v["result"].clone();
            }
        }
    }

    /// A browser-level command.
    pub fn call(&mut self, method: &str, params: Value) -> Value {
        self.send(method, params, None)
    }

    /// A command to the page.
    pub fn page(&mut self, method: &str, params: Value) -> Value {
        let s = self.session.clone();
        self.send(method, params, Some(s))
    }

    /// Evaluates `expr` in the page (awaiting a promise), its value as JSON.
    pub fn eval(&mut self, expr: &str) -> Value {
        let r = self.page(
            "Runtime.evaluate",
            json!({ "expression": expr, "returnByValue": true, "awaitPromise": true }),
        );
        if let Some(e) = r.get("exceptionDetails") {
            panic!("{expr}: {e}");
        }
        r["result"]["value"].clone()
    }

    /// Opens `file` and waits until `ready` (a JS expression) is true (120 s at most).
    pub fn open(&mut self, file: &Path, ready: &str) {
        let url = format!("file://{}", file.display());
        self.page("Page.navigate", json!({ "url": url }));
        let t0 = std::time::Instant::now();
        loop {
            let r = self.page(
                "Runtime.evaluate",
                json!({ "expression": format!("!!({ready})"), "returnByValue": true }),
            );
            if r["result"]["value"] == true {
                return;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(120),
                "{}: not ready in 120 s",
                file.display()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Presses and releases `key` (a printable character).
    pub fn key(&mut self, key: &str) {
        let c = key.chars().next().unwrap();
        let vk = c.to_ascii_uppercase() as u32;
        for kind in ["keyDown", "keyUp"] {
            let mut p = json!({ "type": kind, "key": key, "windowsVirtualKeyCode": vk });
            if kind == "keyDown" {
                p["text"] = key.into();
            }
            self.page("Input.dispatchKeyEvent", p);
        }
    }

    /// Moves the mouse to `(x, y)` (CSS pixels of the page's viewport).
    pub fn mouse_to(&mut self, x: f64, y: f64) {
        self.page(
            "Input.dispatchMouseEvent",
            json!({ "type": "mouseMoved", "x": x, "y": y }),
        );
    }

    /// A PNG of the viewport.
    pub fn screenshot(&mut self) -> Vec<u8> {
        use base64::Engine;
        let r = self.page("Page.captureScreenshot", json!({ "format": "png" }));
        base64::engine::general_purpose::STANDARD
            .decode(r["data"].as_str().expect("data"))
            .expect("base64")
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

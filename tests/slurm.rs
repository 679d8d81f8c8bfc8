//! The docs' Slurm recipe, run as written on a real single-node Slurm cluster (Debian's
//! `slurm-wlm` and `munge`) that the test starts in a temporary folder and stops by the PIDs
//! it started: the array of shards, the merge that runs only after every task succeeded, a
//! shard that fails refused by the merge, its re-run submitted as the docs say, and the merged
//! folder bit-identical to an unsharded run's.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::refshade;

/// The docs' `sh` blocks that follow the line starting with `# Slurm:` (the recipe) and the
/// re-run block after it, as written.
fn recipe_blocks() -> (String, String) {
    let doc = include_str!("../docs/outside-renderers.md");
    let mut blocks = doc.split("```sh\n").skip(1).map(|b| {
        b.split_once("```")
            .expect("a closed code block")
            .0
            .to_string()
    });
    let array = blocks
        .by_ref()
        .find(|b| b.starts_with("# Slurm:"))
        .expect("the Slurm recipe in docs/outside-renderers.md");
    let rerun = blocks.next().expect("the re-run block after it");
    assert!(rerun.contains("sbatch --wait"), "{rerun}");
    (array, rerun)
}

/// Whether every program the cluster needs is on PATH.
fn have_slurm() -> bool {
    [
        "munged",
        "slurmctld",
        "slurmd",
        "sbatch",
        "scontrol",
        "squeue",
    ]
    .iter()
    .all(|p| {
        Command::new("sh")
            .args(["-c", &format!("command -v {p}")])
            .stdout(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    })
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// munged, slurmctld and slurmd, each a child of this test in `root`; killed on drop.
struct Cluster {
    root: PathBuf,
    conf: PathBuf,
    daemons: Vec<(&'static str, Child)>,
}

impl Cluster {
    fn start(root: &Path) -> Cluster {
        let dir = |d: &str| {
            let p = root.join(d);
            std::fs::create_dir_all(&p).unwrap();
            p
        };
        let munge = dir("munge");
        let (state, spool, log) = (dir("state"), dir("spool"), dir("log"));
        // a fresh key: munged refuses one others may read
        let key = munge.join("munge.key");
        let bytes: Vec<u8> = (0..1024u32)
            .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
            .collect();
        std::fs::write(&key, bytes).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
        std::fs::set_permissions(&munge, std::fs::Permissions::from_mode(0o700)).unwrap();
        let socket = munge.join("sock");
        let user = String::from_utf8(Command::new("id").arg("-un").output().unwrap().stdout)
            .unwrap()
            .trim()
            .to_string();
        let conf = root.join("slurm.conf");
        let p = |p: &Path| p.display().to_string();
        std::fs::write(root.join("plugstack.conf"), "").unwrap();
        std::fs::write(
            &conf,
            format!(
                "ClusterName=refshade-test\nSlurmctldHost=localhost\n\
                 SlurmUser={user}\nSlurmdUser={user}\n\
                 SlurmctldPort={}\nSlurmdPort={}\n\
                 AuthType=auth/munge\nCredType=cred/munge\nAuthInfo=socket={}\n\
                 StateSaveLocation={}\nSlurmdSpoolDir={}\n\
                 SlurmctldPidFile={}/slurmctld.pid\nSlurmdPidFile={}/slurmd.pid\n\
                 SlurmctldLogFile={}/slurmctld.log\nSlurmdLogFile={}/slurmd.log\n\
                 ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n\
                 JobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n\
                 JobCompType=jobcomp/none\nSchedulerType=sched/builtin\n\
                 SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\nMpiDefault=none\n\
                 ReturnToService=2\nPlugStackConfig={}/plugstack.conf\n\
                 MinJobAge=3600\n\
                 # the recipe asks 4 CPUs a task: the node declares 4 whatever the machine has\n\
                 SlurmdParameters=config_overrides\n\
                 NodeName=refshade-node NodeHostname=localhost NodeAddr=127.0.0.1 CPUs=4 State=UNKNOWN\n\
                 PartitionName=test Nodes=refshade-node Default=YES MaxTime=INFINITE State=UP\n",
                free_port(),
                free_port(),
                p(&socket),
                p(&state),
                p(&spool),
                p(root),
                p(root),
                p(&log),
                p(&log),
                p(root),
            ),
        )
        .unwrap();
        let mut c = Cluster {
            root: root.to_owned(),
            conf: conf.clone(),
            daemons: Vec::new(),
        };
        let spawn = |name: &'static str, cmd: &mut Command| {
            let out = std::fs::File::create(log.join(format!("{name}.out"))).unwrap();
            let child = cmd
                .stdout(out.try_clone().unwrap())
                .stderr(out)
                .spawn()
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            (name, child)
        };
        c.daemons.push(spawn(
            "munged",
            Command::new("munged").args([
                "-F".to_string(),
                "-f".into(),
                format!("--key-file={}", p(&key)),
                format!("--socket={}", p(&socket)),
                format!("--pid-file={}/munged.pid", p(&munge)),
                format!("--log-file={}/munged.log", p(&log)),
                format!("--seed-file={}/munged.seed", p(&munge)),
            ]),
        ));
        c.wait_for("munge's socket", || socket.exists());
        c.daemons.push(spawn(
            "slurmctld",
            Command::new("slurmctld").arg("-D").arg("-f").arg(&conf),
        ));
        c.wait_for("slurmctld", || {
            c.run("scontrol", &["ping"]).contains("is UP")
        });
        c.daemons.push(spawn(
            "slurmd",
            Command::new("slurmd")
                .arg("-D")
                .arg("-f")
                .arg(&conf)
                .args(["-N", "refshade-node"]),
        ));
        c.wait_for("the node to be idle", || {
            c.run("sinfo", &["-h", "-o", "%T"]).trim() == "idle"
        });
        c
    }

    /// A client command's stdout (empty when it fails).
    fn run(&self, program: &str, args: &[&str]) -> String {
        Command::new(program)
            .args(args)
            .env("SLURM_CONF", &self.conf)
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
            .unwrap_or_default()
    }

    /// The daemons' logs, for a failure's message.
    fn logs(&self) -> String {
        let mut s = String::new();
        for e in std::fs::read_dir(self.root.join("log")).unwrap().flatten() {
            let text = std::fs::read_to_string(e.path()).unwrap_or_default();
            let tail: Vec<&str> = text.lines().rev().take(15).collect();
            s += &format!("--- {}\n", e.path().display());
            for l in tail.into_iter().rev() {
                s += l;
                s += "\n";
            }
        }
        s
    }

    fn wait_for(&self, what: &str, mut done: impl FnMut() -> bool) {
        let t = Instant::now();
        while !done() {
            assert!(
                t.elapsed() < Duration::from_secs(240),
                "timed out waiting for {what}\n{}",
                self.logs()
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// Waits until the queue is empty.
    fn drain(&self) {
        self.wait_for("the queue to empty", || {
            self.run("squeue", &["-h", "-o", "%i %T"]).trim().is_empty()
        });
    }

    /// A finished job's `JobState`.
    fn state(&self, job: &str) -> String {
        let s = self.run("scontrol", &["show", "job", job]);
        s.split_whitespace()
            .find_map(|w| w.strip_prefix("JobState="))
            .unwrap_or("?")
            .to_string()
    }

    /// Runs a docs block with `sh` in `dir` (refshade on PATH, the cluster's config).
    fn sh(&self, dir: &Path, script: &str) -> std::process::Output {
        let bin = Path::new(env!("CARGO_BIN_EXE_refshade")).parent().unwrap();
        let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap());
        Command::new("sh")
            .args(["-ec", script])
            .current_dir(dir)
            .env("SLURM_CONF", &self.conf)
            .env("PATH", path)
            .output()
            .unwrap()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // slurmd first (it runs the jobs), munged last (the others authenticate with it)
        for (_, child) in self.daemons.iter_mut().rev() {
            let _ = Command::new("kill")
                .args(["-TERM", &child.id().to_string()])
                .status();
            let t = Instant::now();
            while child.try_wait().ok().flatten().is_none() && t.elapsed() < Duration::from_secs(10)
            {
                std::thread::sleep(Duration::from_millis(50));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Every file below `dir` but the manifests, by relative path, with its bytes.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if !p
                .file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("manifest")
            {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

const MESH: &str = "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n";

#[test]
fn the_docs_slurm_recipe_runs_shards_refuses_a_failed_one_and_merges_its_rerun() {
    if !have_slurm() {
        assert!(
            std::env::var_os("CI").is_none(),
            "no Slurm (munged, slurmctld, slurmd, sbatch): .ci/run installs slurm-wlm and munge"
        );
        eprintln!("skipped: no Slurm (apt-get install slurm-wlm munge)");
        return;
    }
    let (array, rerun) = recipe_blocks();
    let d = tempfile::tempdir().unwrap();
    let d = d.path();
    let cluster = Cluster::start(&d.join("cluster"));
    // a suite in folders; the scene of shard 3/16 (the one the docs re-run) needs a mesh
    // that is not there yet
    let s = d.join("scenes");
    std::fs::create_dir_all(s.join("lights")).unwrap();
    std::fs::create_dir_all(s.join("meshes")).unwrap();
    for (i, n) in ["a", "b", "lights/c", "lights/d", "e"].iter().enumerate() {
        let text = crate::common::icosphere_scene(40 + 4 * i as u32, 30, 2, 0.5, [0.1; 3]);
        std::fs::write(s.join(format!("{n}.toml")), text).unwrap();
    }
    let broken = (0..)
        .map(|i| format!("tri{i}"))
        .find(|n| refshade::golden::Shard::of(n, 16) == 3)
        .unwrap();
    std::fs::write(
        s.join(format!("{broken}.toml")),
        "[render]\nwidth = 32\nheight = 24\nmodel = \"lambert\"\n\
         [camera]\neye = [0.0, 0.0, 3.0]\nfov_y_deg = 60.0\n\
         [[light]]\nkind = \"point\"\nposition = [0.5, 0.5, 3.0]\nintensity = [1.0, 1.0, 1.0]\n\
         [[object]]\nmesh = \"meshes/tri.obj\"\nnormals = \"faceted\"\n",
    )
    .unwrap();
    let refs = d.join("shared/refs");
    std::fs::create_dir_all(&refs).unwrap();
    let here = |block: &str| block.replace("/shared/refs", &refs.display().to_string());

    // the array and the merge, as written: shard 3 fails, so the merge never runs
    let o = cluster.sh(d, &here(&array));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let merge_job = out
        .split_whitespace()
        .last()
        .expect("the merge job's id")
        .to_string();
    cluster.drain();
    let array_job = (merge_job.parse::<u64>().unwrap() - 1).to_string();
    assert_eq!(
        cluster.state(&format!("{array_job}_3")),
        "FAILED",
        "{}",
        cluster.logs()
    );
    assert_eq!(cluster.state(&format!("{array_job}_1")), "COMPLETED");
    assert_eq!(
        cluster.state(&merge_job),
        "CANCELLED",
        "afterok, kill-on-invalid-dep"
    );
    for k in 1..=16 {
        assert!(
            refs.join(format!("manifest.shard-{k}-of-16.json")).exists(),
            "every task wrote its shard's manifest ({k})"
        );
    }
    assert!(!refs.join("manifest.json").exists());
    // the merge a user runs then: refused, naming the shard, its scene and its command
    let o = refshade(
        d,
        &["references", "--merge", "-o", &refs.display().to_string()],
    );
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("shard 3/16 is not finished")
            && err.contains(&format!("{broken} (failed:"))
            && err.contains("--shard 3/16"),
        "{err}"
    );
    assert!(!refs.join("manifest.json").exists());

    // fix what failed, the re-run block as written: the suite is whole
    std::fs::write(s.join("meshes/tri.obj"), MESH).unwrap();
    let o = cluster.sh(d, &here(&rerun));
    assert!(
        o.status.success(),
        "{}{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
        cluster.logs()
    );
    let merged = json(&refs.join("manifest.json"));
    assert_eq!(merged["complete"], true);
    assert_eq!(merged["scenes"].as_object().unwrap().len(), 6);

    // bit-identical to one unsharded run of the same suite (outside Slurm)
    let whole = d.join("whole/refs");
    std::fs::create_dir_all(whole.parent().unwrap()).unwrap();
    let o = refshade(
        d,
        &["references", "scenes/", "-o", &whole.display().to_string()],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (a, b) = (files(&refs), files(&whole));
    assert_eq!(
        a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        b.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(
            x == y,
            "{name} differs between the merged and the unsharded run"
        );
    }
    assert_eq!(
        merged["scenes"],
        json(&whole.join("manifest.json"))["scenes"]
    );
}

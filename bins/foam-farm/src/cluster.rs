//! What the Slurm cluster offers a job, asked before anything is submitted (`scontrol
//! show partition` and `scontrol show node`): its partitions, and the most CPUs a node of
//! each can give one task. A job that asks for more would wait in the queue forever
//! (reason PartitionConfig), so `submit` refuses it, and `--sim-cpus`'s default is lowered
//! to what the partition has.

use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::process::Command;

/// A partition, as far as a job of one task on one node cares.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Partition {
    pub name: String,
    /// The cluster's default partition (`Default=YES`).
    pub default: bool,
    /// The most CPUs one node of it gives a task: its largest node's (`CPUEfctv`, else
    /// `CPUTot`), at most the partition's `MaxCPUsPerNode`; 0 for a partition without
    /// nodes.
    pub cpus: u32,
    /// Its largest node's CPUs, before `MaxCPUsPerNode`.
    pub node_cpus: u32,
}

/// The value of `KEY=` in a line of `scontrol show ... --oneliner`.
pub fn field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    line.split(' ')
        .find_map(|w| w.strip_prefix(key)?.strip_prefix('='))
}

/// The partitions of `scontrol show partition --oneliner` with the CPUs of the nodes of
/// `scontrol show node --oneliner`.
pub fn parse(partitions: &str, nodes: &str) -> Vec<Partition> {
    let mut node_cpus: BTreeMap<&str, u32> = BTreeMap::new();
    for line in nodes.lines() {
        let cpus = field(line, "CPUEfctv")
            .or_else(|| field(line, "CPUTot"))
            .and_then(|c| c.parse::<u32>().ok())
            .unwrap_or(0);
        for p in field(line, "Partitions").unwrap_or("").split(',') {
            let e = node_cpus.entry(p).or_default();
            *e = (*e).max(cpus);
        }
    }
    partitions
        .lines()
        .filter_map(|line| {
            let name = field(line, "PartitionName")?;
            let node = node_cpus.get(name).copied().unwrap_or(0);
            let limit = field(line, "MaxCPUsPerNode").and_then(|m| m.parse::<u32>().ok());
            Some(Partition {
                name: name.to_string(),
                default: field(line, "Default") == Some("YES"),
                cpus: limit.map_or(node, |l| l.min(node)),
                node_cpus: node,
            })
        })
        .collect()
}

fn scontrol(what: &str) -> Result<String> {
    let out = Command::new("scontrol")
        .args(["show", what, "--oneliner"])
        .output()
        .context("cannot run scontrol (is Slurm's client installed and on PATH?)")?;
    if !out.status.success() {
        bail!(
            "scontrol show {what} failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// The cluster's partitions, asked of scontrol.
pub fn query() -> Result<Vec<Partition>> {
    let parts = parse(&scontrol("partition")?, &scontrol("node")?);
    if parts.is_empty() {
        bail!("scontrol show partition lists no partition");
    }
    Ok(parts)
}

/// The partitions named by the sbatch options `--partition=P`, `--partition P`, `-pP` or
/// `-p P` (the last one, as sbatch reads them; a comma list), else by `SBATCH_PARTITION`
/// (`env`); `None` when neither names any (the cluster's default then).
pub fn named(sbatch_args: &[String], env: Option<&str>) -> Option<Vec<String>> {
    let mut last = None;
    let mut args = sbatch_args.iter();
    while let Some(a) = args.next() {
        if let Some(v) = a.strip_prefix("--partition=") {
            last = Some(v.to_string());
        } else if a == "--partition" || a == "-p" {
            last = args.next().cloned();
        } else if let Some(v) = a.strip_prefix("-p") {
            last = Some(v.to_string());
        }
    }
    let list = last.or_else(|| env.map(str::to_string))?;
    let names: Vec<String> = list
        .split(',')
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .map(str::to_string)
        .collect();
    (!names.is_empty()).then_some(names)
}

/// The partitions a job goes to: those `named`, else the default one; an error naming
/// what the cluster has when a named one does not exist or there is no default.
pub fn chosen<'a>(all: &'a [Partition], named: Option<&[String]>) -> Result<Vec<&'a Partition>> {
    let list = || {
        all.iter()
            .map(|p| p.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    match named {
        Some(names) => names
            .iter()
            .map(|n| match all.iter().find(|p| &p.name == n) {
                Some(p) => Ok(p),
                None => bail!(
                    "--sbatch-arg: the cluster has no partition {n:?} (its partitions: {})",
                    list()
                ),
            })
            .collect(),
        None => match all.iter().find(|p| p.default) {
            Some(p) => Ok(vec![p]),
            None => bail!(
                "the cluster has no default partition: name one with \
                 --sbatch-arg=--partition=NAME (its partitions: {})",
                list()
            ),
        },
    }
}

/// The most CPUs one task can have in any of `parts`.
pub fn most_cpus(parts: &[&Partition]) -> u32 {
    parts.iter().map(|p| p.cpus).max().unwrap_or(0)
}

/// Refuses a task of `cpus` CPUs (asked for by `flag`) that no node of `parts` can run,
/// saying what they have.
pub fn check(parts: &[&Partition], cpus: u32, flag: &str, step: &str) -> Result<()> {
    if cpus <= most_cpus(parts) {
        return Ok(());
    }
    let have: Vec<String> = parts
        .iter()
        .map(|p| {
            let limit = if p.cpus < p.node_cpus {
                format!(", MaxCPUsPerNode={}", p.cpus)
            } else {
                String::new()
            };
            if p.node_cpus == 0 {
                format!("{} has no nodes", p.name)
            } else {
                format!(
                    "{}: its largest node has {} CPUs{limit}",
                    p.name, p.node_cpus
                )
            }
        })
        .collect();
    bail!(
        "{flag} {cpus}: the {step} job could never run, no node of the partition{} gives one \
         task {cpus} CPUs ({}); ask for {} or fewer, or another partition \
         (--sbatch-arg=--partition=NAME)",
        if parts.len() == 1 { "" } else { "s" },
        have.join("; "),
        most_cpus(parts).max(1)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const PARTS: &str = "PartitionName=debug AllowGroups=ALL Default=YES MaxCPUsPerNode=UNLIMITED Nodes=n[1-2] State=UP\n\
        PartitionName=big Default=NO MaxCPUsPerNode=UNLIMITED Nodes=fat State=UP\n\
        PartitionName=capped Default=NO MaxCPUsPerNode=3 Nodes=fat State=UP\n\
        PartitionName=empty Default=NO MaxCPUsPerNode=UNLIMITED State=UP\n";
    const NODES: &str = "NodeName=n1 Arch=x86_64 CPUAlloc=0 CPUEfctv=2 CPUTot=2 OS=Linux 6.1 #1 SMP Partitions=debug State=IDLE\n\
        NodeName=n2 CPUTot=4 Partitions=debug State=DOWN+DRAIN\n\
        NodeName=fat CPUEfctv=60 CPUTot=64 Partitions=big,capped State=IDLE\n";

    #[test]
    fn partitions_have_their_largest_nodes_cpus_within_their_limit() {
        let p = parse(PARTS, NODES);
        let got: Vec<(&str, bool, u32, u32)> = p
            .iter()
            .map(|p| (p.name.as_str(), p.default, p.cpus, p.node_cpus))
            .collect();
        assert_eq!(
            got,
            [
                ("debug", true, 4, 4),
                ("big", false, 60, 60),
                ("capped", false, 3, 60),
                ("empty", false, 0, 0)
            ]
        );
        assert_eq!(field("A=1 Reason=x", "Reason"), Some("x"));
        assert_eq!(field("ReasonX=1", "Reason"), None);
    }

    #[test]
    fn the_jobs_partition_is_the_last_named_else_the_default() {
        let a = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(named(&a(&["--partition=big"]), None), Some(a(&["big"])));
        assert_eq!(
            named(&a(&["-p", "big", "--partition", "debug,capped"]), None),
            Some(a(&["debug", "capped"]))
        );
        assert_eq!(
            named(&a(&["-pbig", "--qos=x"]), Some("debug")),
            Some(a(&["big"]))
        );
        assert_eq!(
            named(&a(&["--qos=x"]), Some("capped")),
            Some(a(&["capped"]))
        );
        assert_eq!(named(&a(&["--qos=x"]), None), None);
        let p = parse(PARTS, NODES);
        assert_eq!(chosen(&p, None).unwrap()[0].name, "debug");
        let e = chosen(&p, Some(&a(&["nope"]))).unwrap_err().to_string();
        assert!(
            e.contains("\"nope\"") && e.contains("debug, big, capped, empty"),
            "{e}"
        );
        let two = chosen(&p, Some(&a(&["capped", "debug"]))).unwrap();
        assert_eq!(most_cpus(&two), 4);
        assert!(check(&two, 4, "--sim-cpus", "sim").is_ok());
        let e = check(&two, 5, "--sim-cpus", "sim").unwrap_err().to_string();
        assert!(
            e.contains("--sim-cpus 5")
                && e.contains("capped: its largest node has 60 CPUs, MaxCPUsPerNode=3")
                && e.contains("debug: its largest node has 4 CPUs")
                && e.contains("ask for 4 or fewer"),
            "{e}"
        );
        let empty = chosen(&p, Some(&a(&["empty"]))).unwrap();
        let e = check(&empty, 1, "--task-cpus", "geom")
            .unwrap_err()
            .to_string();
        assert!(e.contains("empty has no nodes"), "{e}");
    }
}

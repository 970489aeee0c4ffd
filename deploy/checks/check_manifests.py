#!/usr/bin/env python3
"""Checks of the rendered Kubernetes manifests that schema validation cannot make.

    check_manifests.py render-fallback KUSTOMIZATION_DIR      # no kustomize here: concatenate
    check_manifests.py check NAME=RENDERED.yaml ...            # the checks below, per render

`render-fallback` prints the resources a kustomization lists (following directories such as
../../base, generating configMapGenerator ConfigMaps without the hash suffix, applying
`namespace:` and `images:`), without its patches, which need a real kustomize.

`check` makes, on every render:
- every workload's pods run as the image's non-root uid (from deploy/Dockerfile's USER), with
  a read-only root file system, no privilege escalation, all capabilities dropped, a seccomp
  profile, no service-account token, and requests and limits for CPU and memory (limit ≥
  request) on every container;
- every uplift-server container (args with --listen) passes only flags the server has
  (server/src/config.rs), listens on 0.0.0.0:8080 with a port named http, has readiness on
  /readyz, liveness on /healthz and a startup probe of at least 60 s, and a grace period of at
  least its preStop sleep plus UPLIFT_SHUTDOWN_GRACE_MS; UPLIFT_* variables are ones the
  server reads (others are reported as notes);
- mounts name defined volumes; claims, ConfigMaps and Secrets named are defined in the render
  (or optional); a /models mount of a query server is read-only;
- an HPA names a Deployment in the render that has no spec.replicas, with min ≤ max; every
  Service and PodDisruptionBudget selector matches some pod template;
- an Indexed Job sets SHARDS = completions, parallelism ≤ completions, restartPolicy Never, and
  its podFailurePolicy names its container; a baked model path it uses exists in the image;
- a StatefulSet of the job API has exactly one replica and a volume claim template.
Exit status 1 on any failure.
"""

import os
import re
import sys

import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
DEPLOY = os.path.dirname(HERE)
ROOT = os.path.dirname(DEPLOY)

failures = []
notes = []


def fail(where, msg):
    failures.append(f"{where}: {msg}")


def note(where, msg):
    notes.append(f"{where}: {msg}")


# ------------------------------------------------------------------------------------------
# Facts from the rest of the repository


def dockerfile_facts():
    text = open(os.path.join(DEPLOY, "Dockerfile"), encoding="utf-8").read()
    users = re.findall(r"^USER\s+(\d+)(?::(\d+))?", text, re.M)
    if not users:
        fail("deploy/Dockerfile", "no numeric USER")
        uid = None
    else:
        uid = int(users[-1][0])
    baked = set(re.findall(r"--out\s+/out(/models/[\w.-]+\.uplift)", text))
    if not baked:
        fail("deploy/Dockerfile", "bakes no model (expected `uplift fit ... --out /out/models/NAME.uplift`)")
    return uid, baked


def server_flags():
    """Flags and UPLIFT_* variables of uplift-server, read from server/src/config.rs."""
    path = os.path.join(ROOT, "server", "src", "config.rs")
    try:
        text = open(path, encoding="utf-8").read()
    except OSError as e:
        fail("server/src/config.rs", f"cannot read it: {e}")
        return set(), set()
    flags, envs = set(), set()
    # `#[arg(...)]` (on one line or several), then doc comments or other attributes, then the field.
    pattern = re.compile(r"#\[arg\((.*?)\)\]\s*(?:(?:///[^\n]*|#\[[^\n]*\])\s*)*pub\s+(\w+)\s*:", re.S)
    for m in pattern.finditer(text):
        attr, field = m.group(1), m.group(2)
        if not re.search(r"\blong\b", attr):
            continue
        explicit = re.search(r'long\s*=\s*"([\w-]+)"', attr)
        flags.add(explicit.group(1) if explicit else field.replace("_", "-"))
        env = re.search(r'env\s*=\s*"(\w+)"', attr)
        if env:
            envs.add(env.group(1))
    token = re.search(r'TOKEN_ENV:\s*&str\s*=\s*"(\w+)"', text)
    if token:
        envs.add(token.group(1))
    envs.add("UPLIFT_CACHE_DIR")  # also read by formats::defaults::cache_dir
    if not flags:
        fail("server/src/config.rs", "found no #[arg(long ...)] flags")
    global DEFAULT_DRAIN_S
    m = re.search(r'env\s*=\s*"UPLIFT_SHUTDOWN_GRACE_MS"[^)]*?default_value_t\s*=\s*([\d_]+)', text, re.S)
    if m:
        DEFAULT_DRAIN_S = int(m.group(1).replace("_", "")) / 1000
    else:
        note("server/src/config.rs", f"no default for UPLIFT_SHUTDOWN_GRACE_MS found; assuming {DEFAULT_DRAIN_S:g} s")
    return flags, envs


DEFAULT_DRAIN_S = 30.0


def check_systemd(envs):
    """The unit's stop timeout covers the drain; the environment file names real variables."""
    unit = open(os.path.join(DEPLOY, "systemd", "uplift-server.service"), encoding="utf-8").read()
    envfile = open(os.path.join(DEPLOY, "systemd", "uplift-server.env"), encoding="utf-8").read()
    where = "deploy/systemd"
    drain = DEFAULT_DRAIN_S
    m = re.search(r"^UPLIFT_SHUTDOWN_GRACE_MS=(\d+)", envfile, re.M)
    if m:
        drain = int(m.group(1)) / 1000
    m = re.search(r"^TimeoutStopSec=(\d+)s?$", unit, re.M)
    if not m:
        fail(where, "no TimeoutStopSec=N in the unit")
    elif int(m.group(1)) <= drain:
        fail(where, f"TimeoutStopSec={m.group(1)} does not exceed the drain ({drain:g} s)")
    named = set(re.findall(r"^#?(UPLIFT_\w+)=", envfile, re.M))
    for v in sorted(named - envs):
        fail(where, f"uplift-server.env sets {v}, which the server does not read")
    for v in sorted(envs - named):
        note(where, f"uplift-server.env does not mention {v}")
    if "--" in re.search(r"^ExecStart=(.*)$", unit, re.M).group(1):
        note(where, "ExecStart passes flags; configuration is meant to live in the environment file")
    return len(named)


def shard_script_env():
    path = os.path.join(DEPLOY, "k8s", "batch", "uplift-shard.sh")
    text = open(path, encoding="utf-8").read()
    return set(re.findall(r"\$\{(\w+):[-?]", text))


# ------------------------------------------------------------------------------------------
# Fallback rendering (no kustomize)


def load_docs(path):
    with open(path, encoding="utf-8") as f:
        return [d for d in yaml.safe_load_all(f) if d]


def render_fallback(kdir, seen=None):
    seen = seen if seen is not None else set()
    kdir = os.path.abspath(kdir)
    if kdir in seen:
        raise SystemExit(f"kustomization cycle at {kdir}")
    seen.add(kdir)
    kfile = os.path.join(kdir, "kustomization.yaml")
    k = load_docs(kfile)[0]
    docs = []
    for res in k.get("resources", []):
        p = os.path.join(kdir, res)
        if os.path.isdir(p):
            docs += render_fallback(p, seen)
        elif os.path.isfile(p):
            docs += load_docs(p)
        else:
            raise SystemExit(f"{kfile}: resource {res} does not exist")
    for gen in k.get("configMapGenerator", []):
        data = {}
        for fname in gen.get("files", []):
            key, _, src = fname.partition("=")
            src = src or key
            with open(os.path.join(kdir, src), encoding="utf-8") as f:
                data[os.path.basename(key)] = f.read()
        docs.append({"apiVersion": "v1", "kind": "ConfigMap", "metadata": {"name": gen["name"]}, "data": data})
    for patch in k.get("patches", []) + k.get("patchesStrategicMerge", []):
        p = patch.get("path") if isinstance(patch, dict) else patch
        if p and not os.path.isfile(os.path.join(kdir, p)):
            raise SystemExit(f"{kfile}: patch {p} does not exist")
        print(f"# fallback render: patch {p} of {kdir} NOT applied (needs kustomize)", file=sys.stderr)
    ns = k.get("namespace")
    images = {i["name"]: i for i in k.get("images", [])}
    for d in docs:
        if ns and d.get("kind") not in ("Namespace",):
            d.setdefault("metadata", {})["namespace"] = ns
        for c in containers_of(d):
            name = c.get("image", "")
            if name in images:
                i = images[name]
                c["image"] = i.get("newName", name) + (":" + i["newTag"] if "newTag" in i else "")
    return docs


# ------------------------------------------------------------------------------------------
# Checks


def pod_spec(d):
    kind = d.get("kind")
    spec = d.get("spec", {})
    if kind in ("Deployment", "StatefulSet", "Job", "DaemonSet", "ReplicaSet"):
        return spec.get("template", {}).get("spec")
    if kind == "CronJob":
        return spec.get("jobTemplate", {}).get("spec", {}).get("template", {}).get("spec")
    if kind == "Pod":
        return spec
    return None


def template_labels(d):
    kind = d.get("kind")
    if kind == "Pod":
        return d.get("metadata", {}).get("labels", {}) or {}
    if kind == "CronJob":
        return d["spec"]["jobTemplate"]["spec"]["template"].get("metadata", {}).get("labels", {}) or {}
    return d.get("spec", {}).get("template", {}).get("metadata", {}).get("labels", {}) or {}


def containers_of(d):
    ps = pod_spec(d)
    if not ps:
        return []
    return list(ps.get("initContainers", []) or []) + list(ps.get("containers", []) or [])


def quantity(q, cpu):
    s = str(q)
    if cpu:
        return float(s[:-1]) / 1000 if s.endswith("m") else float(s)
    units = {"Ki": 2**10, "Mi": 2**20, "Gi": 2**30, "Ti": 2**40, "k": 1e3, "M": 1e6, "G": 1e9, "T": 1e12}
    for u, f in units.items():
        if s.endswith(u):
            return float(s[: -len(u)]) * f
    return float(s)


def env_value(c, name):
    for e in c.get("env", []) or []:
        if e.get("name") == name:
            return e.get("value")
    return None


def check_render(name, docs, uid, baked, flags, envs, script_env):
    by_kind = {}
    for d in docs:
        by_kind.setdefault(d.get("kind"), {})[d.get("metadata", {}).get("name")] = d
    names = lambda kind: set(by_kind.get(kind, {}))  # noqa: E731
    workloads = [d for d in docs if pod_spec(d) is not None]
    if not workloads:
        fail(name, "no workload in the render")

    for d in workloads:
        where = f"{name}: {d['kind']}/{d['metadata']['name']}"
        ps = pod_spec(d)
        psc = ps.get("securityContext", {}) or {}
        if psc.get("runAsNonRoot") is not True:
            fail(where, "pod securityContext.runAsNonRoot is not true")
        if uid is not None and psc.get("runAsUser") != uid:
            fail(where, f"pod runs as uid {psc.get('runAsUser')}, the image's USER is {uid}")
        if (psc.get("seccompProfile") or {}).get("type") not in ("RuntimeDefault", "Localhost"):
            fail(where, "no seccompProfile RuntimeDefault")
        if ps.get("automountServiceAccountToken") is not False:
            fail(where, "automountServiceAccountToken is not false")
        volumes = {v["name"]: v for v in ps.get("volumes", []) or []}
        for v in volumes.values():
            pvc = v.get("persistentVolumeClaim")
            if pvc and pvc["claimName"] not in names("PersistentVolumeClaim"):
                fail(where, f"volume {v['name']}: claim {pvc['claimName']} is not in this render")
            cm = v.get("configMap")
            if cm and cm["name"] not in names("ConfigMap") and not cm.get("optional"):
                fail(where, f"volume {v['name']}: ConfigMap {cm['name']} is not in this render")
        templates = {t["metadata"]["name"] for t in d.get("spec", {}).get("volumeClaimTemplates", []) or []}
        for c in containers_of(d):
            cw = f"{where} container {c['name']}"
            sc = c.get("securityContext", {}) or {}
            if sc.get("readOnlyRootFilesystem") is not True:
                fail(cw, "readOnlyRootFilesystem is not true")
            if sc.get("allowPrivilegeEscalation") is not False:
                fail(cw, "allowPrivilegeEscalation is not false")
            if "ALL" not in ((sc.get("capabilities") or {}).get("drop") or []):
                fail(cw, "capabilities do not drop ALL")
            res = c.get("resources", {}) or {}
            for kind in ("cpu", "memory"):
                req = (res.get("requests") or {}).get(kind)
                lim = (res.get("limits") or {}).get(kind)
                if req is None or lim is None:
                    fail(cw, f"no {kind} request and limit")
                elif quantity(lim, kind == "cpu") < quantity(req, kind == "cpu"):
                    fail(cw, f"{kind} limit {lim} below the request {req}")
            for m in c.get("volumeMounts", []) or []:
                if m["name"] not in volumes and m["name"] not in templates:
                    fail(cw, f"mounts {m['name']}, which is no volume of the pod")
            for e in c.get("env", []) or []:
                ref = (e.get("valueFrom") or {}).get("secretKeyRef")
                # The job database's Secret comes from its operator or by hand (check_shared_jobs).
                external = e["name"] == "UPLIFT_JOBS_DB"
                if ref and not ref.get("optional") and not external and ref["name"] not in names("Secret"):
                    fail(cw, f"env {e['name']} needs Secret {ref['name']}, which is not optional nor in the render")
            args = [str(a) for a in c.get("args", []) or []]
            if "--listen" in args:
                check_server_container(cw, d, ps, c, args, flags, envs)
            elif c.get("command"):
                for e in c.get("env", []) or []:
                    n = e["name"]
                    if n.startswith("UPLIFT_") and n not in envs and n not in script_env:
                        note(cw, f"env {n} is read by neither uplift-server nor uplift-shard.sh")

    for hpa in by_kind.get("HorizontalPodAutoscaler", {}).values():
        where = f"{name}: HorizontalPodAutoscaler/{hpa['metadata']['name']}"
        ref = hpa["spec"]["scaleTargetRef"]
        target = by_kind.get(ref["kind"], {}).get(ref["name"])
        if target is None:
            fail(where, f"targets {ref['kind']}/{ref['name']}, not in this render")
        elif "replicas" in target.get("spec", {}):
            fail(where, f"{ref['kind']}/{ref['name']} sets spec.replicas, which would fight the HPA on every apply")
        lo, hi = hpa["spec"].get("minReplicas", 1), hpa["spec"]["maxReplicas"]
        if lo > hi:
            fail(where, f"minReplicas {lo} > maxReplicas {hi}")
        if not any(m.get("resource", {}).get("name") == "cpu" for m in hpa["spec"].get("metrics", [])):
            fail(where, "does not scale on CPU")

    def selects(selector):
        return [w for w in workloads if selector and all(template_labels(w).get(k) == v for k, v in selector.items())]

    for svc in by_kind.get("Service", {}).values():
        where = f"{name}: Service/{svc['metadata']['name']}"
        sel = svc["spec"].get("selector")
        matched = selects(sel)
        if not matched:
            fail(where, f"selector {sel} matches no pod template")
        for p in svc["spec"].get("ports", []):
            tp = p.get("targetPort")
            if isinstance(tp, str):
                if not any(tp in [cp.get("name") for c in containers_of(w) for cp in c.get("ports", []) or []] for w in matched):
                    fail(where, f"targetPort {tp} is no named port of the selected pods")
    for pdb in by_kind.get("PodDisruptionBudget", {}).values():
        where = f"{name}: PodDisruptionBudget/{pdb['metadata']['name']}"
        if not selects(pdb["spec"].get("selector", {}).get("matchLabels")):
            fail(where, "selector matches no pod template")
        if pdb["spec"].get("minAvailable") not in (None, 0, "0%"):
            note(where, "minAvailable blocks drains of a one-replica overlay; maxUnavailable does not")

    for job in by_kind.get("Job", {}).values():
        where = f"{name}: Job/{job['metadata']['name']}"
        spec = job["spec"]
        ps = pod_spec(job)
        if spec.get("completionMode") == "Indexed":
            comp, par = spec.get("completions"), spec.get("parallelism", 1)
            if comp is None:
                fail(where, "Indexed without completions")
            if comp is not None and par > comp:
                fail(where, f"parallelism {par} > completions {comp}")
            if ps.get("restartPolicy") != "Never":
                fail(where, "restartPolicy must be Never (podFailurePolicy, per-index retries)")
            cnames = {c["name"] for c in ps.get("containers", [])}
            for rule in (spec.get("podFailurePolicy") or {}).get("rules", []):
                on = rule.get("onExitCodes")
                if on and on.get("containerName") not in cnames:
                    fail(where, f"podFailurePolicy names container {on.get('containerName')}, not in the pod")
            for c in ps.get("containers", []):
                shards = env_value(c, "SHARDS")
                if shards is None:
                    fail(where, f"container {c['name']}: no SHARDS for the shard script")
                elif comp is not None and int(shards) != comp:
                    fail(where, f"SHARDS={shards} but completions={comp}: shards would be lost or fail")
                model = env_value(c, "TEXTURE_MODEL")
                if model and model.startswith("/models/") and model not in baked:
                    fail(where, f"TEXTURE_MODEL {model} is not the model baked into the image ({sorted(baked)})")
                for e in c.get("env", []) or []:
                    if e["name"] not in script_env and not e["name"].startswith("UPLIFT_") and e["name"] not in ("TMPDIR", "HOME", "RUST_LOG"):
                        fail(where, f"env {e['name']} is not read by uplift-shard.sh")

    for sts in by_kind.get("StatefulSet", {}).values():
        where = f"{name}: StatefulSet/{sts['metadata']['name']}"
        shared = any(jobs_db(c) for c in containers_of(sts))
        if sts["spec"].get("replicas", 1) != 1 and not shared:
            fail(where, "the job API's embedded store is single-writer: replicas must be 1")
        if not sts["spec"].get("volumeClaimTemplates"):
            fail(where, "no volumeClaimTemplates for the store")
        if sts["spec"].get("serviceName") not in names("Service"):
            fail(where, f"serviceName {sts['spec'].get('serviceName')} is not in this render")
    check_jobs_routing(name, by_kind, workloads, selects)
    images = {c.get("image") for w in workloads for c in containers_of(w)}
    if len(images) > 1:
        note(name, f"several images: {sorted(images)}")
    return {k: len(v) for k, v in by_kind.items()}


def jobs_enabled(c):
    """True when an uplift-server container turns the job API on (`--jobs` or UPLIFT_JOBS)."""
    args = [str(a) for a in c.get("args", []) or []]
    if "--jobs" in args or any(a.startswith("--jobs=") and a.split("=", 1)[1] in TRUTHY for a in args):
        return True
    return str(env_value(c, "UPLIFT_JOBS") or "").lower() in TRUTHY


TRUTHY = {"true", "1", "yes", "on", "y"}

# Job workloads seen, by store: the single-node one keeps SQLite, the farm's shares PostgreSQL.
JOB_STORES = {}


def jobs_db(c):
    """True when an uplift-server container keeps its job records in PostgreSQL (--jobs-db or
    UPLIFT_JOBS_DB), shared by every replica."""
    args = [str(a) for a in c.get("args", []) or []]
    if "--jobs-db" in args or any(a.startswith("--jobs-db=") for a in args):
        return True
    return any(e["name"] == "UPLIFT_JOBS_DB" for e in c.get("env", []) or [])


def check_shared_jobs(where, w, c, by_kind):
    """A job replica on the shared PostgreSQL store: the URL from a Secret (it holds a password),
    the data directory on a ReadWriteMany claim every replica mounts, a replica id unique per pod,
    a sane lease."""
    env = {e["name"]: e for e in c.get("env", []) or []}
    db = env.get("UPLIFT_JOBS_DB")
    if db is not None and "value" in db:
        fail(where, "UPLIFT_JOBS_DB is a literal; take it from a Secret (secretKeyRef): the URL holds the password")
    ref = ((db or {}).get("valueFrom") or {}).get("secretKeyRef") or {}
    if ref.get("optional"):
        fail(where, "the UPLIFT_JOBS_DB Secret must not be optional: without it the replicas would each fall back to SQLite")
    data = env_value(c, "UPLIFT_DATA_DIR")
    if data is None:
        fail(where, "UPLIFT_DATA_DIR is not set: --jobs-db needs the shared data directory")
    else:
        mount = next((m for m in c.get("volumeMounts", []) or [] if m["mountPath"].rstrip("/") == str(data).rstrip("/")), None)
        vol = None if mount is None else next((v for v in pod_spec(w).get("volumes", []) or [] if v["name"] == mount["name"]), None)
        claim = ((vol or {}).get("persistentVolumeClaim") or {}).get("claimName")
        pvc = by_kind.get("PersistentVolumeClaim", {}).get(claim)
        if mount is None or mount.get("readOnly"):
            fail(where, f"UPLIFT_DATA_DIR {data} is not a writable volume mount")
        elif pvc is None:
            fail(where, f"UPLIFT_DATA_DIR {data} is not on a PersistentVolumeClaim of this render: replicas would not share it")
        elif "ReadWriteMany" not in (pvc["spec"].get("accessModes") or []):
            fail(where, f"claim {claim} is not ReadWriteMany: every job replica must mount the same data directory")
    rid = env.get("UPLIFT_REPLICA_ID")
    if rid is not None and "value" in rid:
        fail(where, "UPLIFT_REPLICA_ID is one literal for every pod; use fieldRef metadata.name (or leave the default)")
    lease = env_value(c, "UPLIFT_JOB_LEASE_MS")
    if lease is not None and not (300 <= int(lease) <= 86_400_000):
        fail(where, f"UPLIFT_JOB_LEASE_MS {lease} is outside 300..=86400000 (the server refuses it)")


def cnpg_clusters():
    """The CloudNativePG Cluster manifests under deploy/k8s/postgres: name -> document."""
    out = {}
    pg = os.path.join(DEPLOY, "k8s", "postgres")
    files = sorted(f for f in os.listdir(pg) if f.endswith(".yaml")) if os.path.isdir(pg) else []
    for f in files:
        for d in load_docs(os.path.join(pg, f)):
            if d.get("kind") == "Cluster" and str(d.get("apiVersion", "")).startswith("postgresql.cnpg.io/"):
                out[d["metadata"]["name"]] = d
    return out


def check_jobs_routing(name, by_kind, workloads, selects):
    """Jobs are opt-in: a job workload is either one SQLite replica (a one-replica StatefulSet)
    or any number sharing PostgreSQL and a ReadWriteMany data volume; no scaled workload keeps
    its own job store, and every Ingress sends /v1/jobs to the job service."""
    servers = [w for w in workloads if any("--listen" in [str(a) for a in c.get("args", []) or []] for c in containers_of(w))]
    jobs_on = []
    for w in servers:
        where = f"{name}: {w['kind']}/{w['metadata']['name']}"
        on = any(jobs_enabled(c) for c in containers_of(w))
        shared = any(jobs_db(c) for c in containers_of(w))
        single = w["kind"] == "StatefulSet" and w["spec"].get("replicas", 1) == 1
        if shared and not on:
            fail(where, "sets UPLIFT_JOBS_DB without --jobs (the server refuses to start)")
        if on:
            JOB_STORES.setdefault("postgres" if shared else "sqlite", []).append(where)
        if on and shared:
            for c in containers_of(w):
                if jobs_db(c):
                    check_shared_jobs(where, w, c, by_kind)
                    ref = (next((e for e in c.get("env", []) or [] if e["name"] == "UPLIFT_JOBS_DB"), {}).get("valueFrom") or {}).get("secretKeyRef") or {}
                    secret = ref.get("name", "")
                    if secret.endswith("-app"):
                        clusters = cnpg_clusters()
                        if secret[: -len("-app")] not in clusters:
                            note(where, f"Secret {secret} looks like CloudNativePG's, but deploy/k8s/postgres has no Cluster {secret[:-4]} (fine for an external database)")
                        elif ref.get("key") != "uri":
                            fail(where, f"CloudNativePG's Secret {secret} holds the URL under key uri, not {ref.get('key')}")
        elif on and not single:
            fail(where, "turns the job API on with the embedded SQLite store, but it is not a one-replica StatefulSet: each replica would keep its own job store (use UPLIFT_JOBS_DB for many replicas)")
        if w["kind"] == "StatefulSet" and w["spec"].get("volumeClaimTemplates") and not on:
            fail(where, "the job service's StatefulSet does not turn the job API on (--jobs / UPLIFT_JOBS=true)")
        for c in containers_of(w):
            args = [str(a) for a in c.get("args", []) or []]
            if not on and ("--data-dir" in args or env_value(c, "UPLIFT_DATA_DIR") is not None):
                fail(where, "sets the job store's directory without --jobs (the server refuses to start)")
        if on:
            jobs_on.append(w)
    jobs_services = {
        svc["metadata"]["name"]
        for svc in by_kind.get("Service", {}).values()
        if any(w in jobs_on for w in selects(svc["spec"].get("selector")))
    }
    services = set(by_kind.get("Service", {}))
    ingresses = list(by_kind.get("Ingress", {}).values())
    if jobs_on and not ingresses:
        fail(name, "the job service has no Ingress sending /v1/jobs to it")
    for ing in ingresses:
        where = f"{name}: Ingress/{ing['metadata']['name']}"
        routed_jobs = False
        for rule in ing["spec"].get("rules", []) or []:
            for p in (rule.get("http") or {}).get("paths", []) or []:
                path = p.get("path", "/")
                svc = ((p.get("backend") or {}).get("service") or {}).get("name")
                if path.rstrip("/") == "/v1/jobs":
                    routed_jobs = True
                    if p.get("pathType") != "Prefix":
                        fail(where, "/v1/jobs must be a Prefix path (it has /v1/jobs/{id}/artifacts/...)")
                    if svc not in jobs_services:
                        fail(where, f"/v1/jobs goes to Service {svc}, which selects no pod with the job API on")
                elif svc in services and svc in jobs_services and path in ("/", ""):
                    fail(where, f"/ goes to the job service {svc}; the query replicas should answer it")
        if not routed_jobs:
            fail(where, "no /v1/jobs path: job requests would reach query replicas, which answer them 503")


def check_server_container(cw, d, ps, c, args, flags, envs):
    for a in args:
        if a.startswith("--"):
            flag = a[2:].split("=", 1)[0]
            if flag not in flags:
                fail(cw, f"uplift-server has no flag --{flag} (server/src/config.rs: {sorted(flags)})")
    listen = args[args.index("--listen") + 1] if args.index("--listen") + 1 < len(args) else ""
    if listen != "0.0.0.0:8080":
        fail(cw, f"--listen {listen}: a container must listen on 0.0.0.0:8080")
    if not any(p.get("containerPort") == 8080 and p.get("name") == "http" for p in c.get("ports", []) or []):
        fail(cw, "no containerPort 8080 named http")
    for probe, path in (("readinessProbe", "/readyz"), ("livenessProbe", "/healthz")):
        got = ((c.get(probe) or {}).get("httpGet") or {}).get("path")
        if got != path:
            fail(cw, f"{probe} path is {got}, expected {path}")
    sp = c.get("startupProbe")
    if not sp:
        fail(cw, "no startupProbe (a first fit of the default model takes seconds to minutes)")
    elif sp.get("periodSeconds", 10) * sp.get("failureThreshold", 3) < 60:
        fail(cw, "startupProbe allows less than 60 s")
    for e in c.get("env", []) or []:
        if e["name"].startswith("UPLIFT_") and e["name"] not in envs:
            note(cw, f"env {e['name']} is not (yet) read by uplift-server")
    grace_ms = env_value(c, "UPLIFT_SHUTDOWN_GRACE_MS")
    drain = int(grace_ms) / 1000 if grace_ms is not None else DEFAULT_DRAIN_S
    sleep = 0
    pre = ((c.get("lifecycle") or {}).get("preStop") or {})
    if "sleep" in pre:
        sleep = pre["sleep"].get("seconds", 0)
    elif "exec" in pre:
        cmd = pre["exec"].get("command", [])
        if len(cmd) == 2 and cmd[0].endswith("sleep"):
            sleep = float(cmd[1])
    if sleep == 0:
        fail(cw, "no preStop sleep: endpoints may still send traffic after SIGTERM")
    tgp = ps.get("terminationGracePeriodSeconds", 30)
    if tgp < sleep + drain:
        fail(cw, f"terminationGracePeriodSeconds {tgp} < preStop {sleep:g} s + drain {drain:g} s")
    for m in c.get("volumeMounts", []) or []:
        if m["mountPath"] == "/models" and d["kind"] == "Deployment" and not m.get("readOnly"):
            fail(cw, "the models mount of a query Deployment must be readOnly")


def main():
    if len(sys.argv) >= 3 and sys.argv[1] == "render-fallback":
        docs = render_fallback(sys.argv[2])
        yaml.safe_dump_all(docs, sys.stdout, sort_keys=False)
        return 0
    if len(sys.argv) < 3 or sys.argv[1] != "check":
        print(__doc__, file=sys.stderr)
        return 64
    uid, baked = dockerfile_facts()
    flags, envs = server_flags()
    script_env = shard_script_env() | {"JOB_COMPLETION_INDEX"}
    n = check_systemd(envs)
    print(f"  systemd: uplift-server.env names {n} variables, all read by the server; TimeoutStopSec covers the drain")
    for arg in sys.argv[2:]:
        name, _, path = arg.partition("=")
        counts = check_render(name, load_docs(path), uid, baked, flags, envs, script_env)
        summary = ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
        print(f"  {name}: {summary}")
    for store in ("sqlite", "postgres"):
        if store not in JOB_STORES:
            fail("renders", f"no job-API workload on the {store} store (jobs-api keeps SQLite, the farm overlay PostgreSQL)")
        else:
            print(f"  job API on {store}: {', '.join(JOB_STORES[store])}")
    clusters = cnpg_clusters()
    for cname, d in clusters.items():
        if d.get("spec", {}).get("instances", 1) < 1:
            fail(f"postgres/{cname}", "instances must be at least 1")
    print(f"  CloudNativePG clusters (deploy/k8s/postgres): {sorted(clusters) or 'none'}")
    for n in notes:
        print(f"  note: {n}")
    for f in failures:
        print(f"  FAIL: {f}")
    print(f"  server flags known from server/src/config.rs: {len(flags)}; image uid {uid}; baked models {sorted(baked)}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())

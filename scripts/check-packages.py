#!/usr/bin/env python3
"""Every library crate ready to publish (docs/packaging.md), checked as .ci/run does:

1. its metadata: description, licence, repository, 1-5 keywords of crates.io's form, 1-5
   categories from crates.io's list (the slugs used here);
2. what `cargo package --list` puts in it: its manifest, its README and its sources, and no
   test-only GPL data (the real GSI Online files are GPL: fixtures/real/gsi, never in a package);
3. `cargo package --no-verify` of them all: every publishable crate packs into a .crate (a
   test-only dependency on a crate above it has no version, so the package leaves it out;
   offline first, the registry's index only if the local one does not resolve);
4. its documentation as docs.rs builds it: the features its `[package.metadata.docs.rs]` names,
   with rustdoc warnings as errors;
5. the declared rust-version: every step of .ci/run builds with exactly that toolchain when it
   is the default one; otherwise the libraries are checked with it (`cargo +VERSION check`), and
   a machine that has neither fails.

Prints one key=value line per crate; exits 1 on the first class of problem found.
"""

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# crates.io category slugs this workspace uses (https://crates.io/category_slugs).
CATEGORIES = {
    "command-line-utilities",
    "date-and-time",
    "development-tools::testing",
    "embedded",
    "hardware-support",
    "mathematics",
    "network-programming",
    "no-std",
    "science::robotics",
    "simulation",
}
KEYWORD = re.compile(r"^[A-Za-z][A-Za-z0-9_-]{0,19}$")
GPL = re.compile(rb"GNU (Affero |Lesser )?General Public License|\bGPL-[23]", re.IGNORECASE)
LICENCE = "MIT OR Apache-2.0"


def run(args, **kw):
    """`args`' stdout; on a failure its stderr is shown and the script stops."""
    done = subprocess.run(args, cwd=ROOT, text=True, capture_output=True, **kw)
    if done.returncode != 0:
        sys.stderr.write(done.stderr)
        sys.exit(f"failed: {' '.join(args)}")
    return done.stdout


def gpl_files():
    """The SHA-256 of every file of the GPL recordings (fixtures/real/gsi): a copy of one in a
    package is found wherever it was put and whatever it is called."""
    hashes = set()
    for top, _, names in os.walk(os.path.join(ROOT, "fixtures", "real", "gsi")):
        for n in names:
            with open(os.path.join(top, n), "rb") as f:
                hashes.add(hashlib.sha256(f.read()).hexdigest())
    return hashes


def main():
    meta = json.loads(run(["cargo", "metadata", "--format-version", "1", "--no-deps"]))
    members = set(meta["workspace_members"])
    crates = [p for p in meta["packages"] if p["id"] in members and p.get("publish") != []]
    problems = []
    gpl_hashes = gpl_files()
    for p in crates:
        name = p["name"]
        for field in ("description", "license", "repository", "rust_version"):
            if not p.get(field):
                problems.append(f"{name}: no {field}")
        if p.get("license") != LICENCE:
            problems.append(f"{name}: licence {p.get('license')!r}, not {LICENCE!r}")
        keywords, categories = p.get("keywords", []), p.get("categories", [])
        if not 1 <= len(keywords) <= 5 or not all(KEYWORD.match(k) for k in keywords):
            problems.append(f"{name}: keywords {keywords} (1-5 of crates.io's form)")
        unknown = [c for c in categories if c not in CATEGORIES]
        if not 1 <= len(categories) <= 5 or unknown:
            problems.append(f"{name}: categories {categories} (unknown: {unknown})")
        files = run(["cargo", "package", "--list", "--allow-dirty", "-p", name]).splitlines()
        needed = ["Cargo.toml", "README.md"]
        if not any(f in files for f in ("src/lib.rs", "src/main.rs")):
            problems.append(f"{name}: no src/lib.rs or src/main.rs in the package")
        problems += [f"{name}: {f} not in the package" for f in needed if f not in files]
        crate_dir = os.path.dirname(p["manifest_path"])
        gpl = []
        for f in files:
            path = os.path.join(crate_dir, f)
            data = open(path, "rb").read() if os.path.isfile(path) else b""
            if ("fixtures/real" in f or f.lower().endswith(".gsi") or GPL.search(data)
                    or hashlib.sha256(data).hexdigest() in gpl_hashes):
                gpl.append(f)
        problems += [f"{name}: GPL data in the package: {f}" for f in gpl]
        print(f"package_files_{name}={len(files)}")
    if problems:
        print("\n".join(problems), file=sys.stderr)
        return 1
    packed = ["cargo", "package", "--no-verify", "--allow-dirty"]
    packed += [a for p in crates for a in ("-p", p["name"])]
    # Offline first (everything was fetched by the build steps before); the registry's index
    # only when the local one does not resolve the packages' manifests.
    offline = subprocess.run(packed + ["--offline"], cwd=ROOT, capture_output=True)
    if offline.returncode != 0:
        run(packed)
    target = meta["target_directory"]
    for p in crates:
        archive = os.path.join(target, "package", f"{p['name']}-{p['version']}.crate")
        if not os.path.isfile(archive):
            print(f"{p['name']}: no {archive}", file=sys.stderr)
            return 1
        print(f"package_bytes_{p['name']}={os.path.getsize(archive)}")
    env = dict(os.environ, RUSTDOCFLAGS="-D warnings")
    for p in crates:
        docs = p.get("metadata") or {}
        features = docs.get("docs", {}).get("rs", {}).get("features", [])
        args = ["cargo", "doc", "--quiet", "--no-deps", "-p", p["name"]]
        if features:
            args += ["--features", ",".join(features)]
        subprocess.run(args, cwd=ROOT, check=True, env=env)
        print(f"docs_rs_{p['name']}=ok features={','.join(features) or 'default'}")
    versions = {p["rust_version"] for p in crates}
    if len(versions) != 1:
        print(f"more than one rust-version: {sorted(versions)}", file=sys.stderr)
        return 1
    msrv = versions.pop()
    rustc = run(["rustc", "--version"]).split()[1]
    release = lambda v: tuple(int(x) for x in re.match(r"(\d+)\.(\d+)", v).groups())
    toolchain = msrv if msrv.count(".") == 2 else f"{msrv}.0"
    listed = run(["rustup", "toolchain", "list"]) if shutil.which("rustup") else ""
    if release(rustc) == release(msrv) and "-" not in rustc:
        print(f"rust_version={msrv} checked=every step (the default toolchain is rustc {rustc})")
    elif any(line.startswith(f"{toolchain}-") for line in listed.splitlines()):
        subprocess.run(["cargo", f"+{toolchain}", "check", "--quiet", "--lib"]
                       + [a for p in crates for a in ("-p", p["name"])], cwd=ROOT, check=True)
        print(f"rust_version={msrv} checked=cargo +{toolchain} check (default rustc {rustc})")
    else:
        print(f"rust-version {msrv}: neither the default toolchain (rustc {rustc}) nor installed",
              file=sys.stderr)
        return 1
    print(f"packages={len(crates)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Writes the Unity `.meta` file of every package asset that lacks one.

    python scripts/unity_meta.py

Unity ignores package files without a `.meta`, and references between assets go through the
GUIDs in them, so they are committed and stable: each GUID is derived from the asset's path in
the package (an MD5 of "com.aero.bindings/<path>"), and existing files are never rewritten.
Covers bindings/csharp (except `~` folders) and, in bindings/csharp/Dist~, the metas of what
`make unity` adds: LICENSE.md, CHANGELOG.md and the native plugins under Plugins/x86_64.
"""

from __future__ import annotations

import hashlib
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = os.path.join(ROOT, "bindings", "csharp")
DIST = os.path.join(PACKAGE, "Dist~")
ADDED_BY_DIST = ["LICENSE.md", "CHANGELOG.md", "Plugins", "Plugins/x86_64",
                 "Plugins/x86_64/libaero.so", "Plugins/x86_64/aero.dll"]

TAIL = "  userData: \n  assetBundleName: \n  assetBundleVariant: \n"


def importer(path: str, is_dir: bool) -> str:
    if is_dir:
        return "folderAsset: yes\nDefaultImporter:\n  externalObjects: {}\n" + TAIL
    name = os.path.basename(path)
    if name.endswith(".cs"):
        return ("MonoImporter:\n  externalObjects: {}\n  serializedVersion: 2\n"
                "  defaultReferences: []\n  executionOrder: 0\n  icon: {instanceID: 0}\n" + TAIL)
    if name.endswith(".asmdef"):
        return "AssemblyDefinitionImporter:\n  externalObjects: {}\n" + TAIL
    if name == "package.json":
        return "PackageManifestImporter:\n  externalObjects: {}\n" + TAIL
    if name == "libaero.so":
        return plugin("Linux", "Linux64")
    if name == "aero.dll":
        return plugin("Windows", "Win64")
    return "TextScriptImporter:\n  externalObjects: {}\n" + TAIL


def plugin(editor_os: str, standalone: str) -> str:
    """A native plugin for the x86_64 editor and player of one OS only."""
    others = [p for p in ("Linux64", "OSXUniversal", "Win", "Win64") if p != standalone]
    excludes = "".join(f"        Exclude {p}: 1\n" for p in others)
    return (
        "PluginImporter:\n  externalObjects: {}\n  serializedVersion: 2\n  iconMap: {}\n"
        "  executionOrder: {}\n  defineConstraints: []\n  isPreloaded: 0\n"
        "  isOverridable: 1\n  isExplicitlyReferenced: 0\n  validateReferences: 1\n"
        "  platformData:\n"
        "  - first:\n      : Any\n    second:\n      enabled: 0\n      settings:\n"
        "        Exclude Editor: 0\n"
        f"        Exclude {standalone}: 0\n{excludes}"
        "  - first:\n      Any: \n    second:\n      enabled: 0\n      settings: {}\n"
        "  - first:\n      Editor: Editor\n    second:\n      enabled: 1\n      settings:\n"
        f"        CPU: x86_64\n        DefaultValueInitialized: true\n        OS: {editor_os}\n"
        f"  - first:\n      Standalone: {standalone}\n    second:\n      enabled: 1\n"
        "      settings:\n        CPU: x86_64\n"
        + TAIL
    )


def write_meta(meta: str, relative: str, is_dir: bool) -> None:
    if os.path.exists(meta):
        return
    guid = hashlib.md5(f"com.aero.bindings/{relative}".encode()).hexdigest()
    os.makedirs(os.path.dirname(meta), exist_ok=True)
    with open(meta, "w", encoding="utf-8") as f:
        f.write(f"fileFormatVersion: 2\nguid: {guid}\n" + importer(relative, is_dir))
    print("wrote", os.path.relpath(meta, ROOT))


def main() -> None:
    for directory, dirs, files in os.walk(PACKAGE):
        dirs[:] = sorted(d for d in dirs if not d.endswith("~") and not d.startswith("."))
        for name in sorted(dirs) + sorted(files):
            if name.endswith(".meta") or name.startswith("."):
                continue
            path = os.path.join(directory, name)
            relative = os.path.relpath(path, PACKAGE).replace(os.sep, "/")
            write_meta(path + ".meta", relative, os.path.isdir(path))
    for relative in ADDED_BY_DIST:
        is_dir = "." not in os.path.basename(relative)
        write_meta(os.path.join(DIST, relative + ".meta"), relative, is_dir)


if __name__ == "__main__":
    main()

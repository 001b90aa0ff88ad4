#!/usr/bin/python3
"""Checks a 3D Slicer scene (.mrml) with Python's own XML parser (xml.etree), independently of
the C++ writer, and prints a JSON summary.

  mrml_peer.py SCENE.mrml

The scene must be well-formed XML with root <MRML>; every node id unique; every *NodeRef and
colorNodeID attribute must name a node of the scene; every fileName (URL-decoded as Slicer
decodes it) must be an existing file relative to the scene's folder. Exit 1 with the reasons
otherwise. The summary lists the nodes (tag, id, name, visibility, file) in order.
"""
import json
import os
import sys
import urllib.parse
import xml.etree.ElementTree as ET


def main(scene_path):
    folder = os.path.dirname(os.path.abspath(scene_path))
    root = ET.parse(scene_path).getroot()  # raises on malformed XML
    problems = []
    if root.tag != "MRML":
        problems.append(f"root element is <{root.tag}>, not <MRML>")
    ids = {}
    for node in root:
        node_id = node.get("id")
        if not node_id:
            problems.append(f"<{node.tag}> has no id")
        elif node_id in ids:
            problems.append(f"id {node_id} appears twice")
        ids[node_id] = node
    nodes = []
    for node in root:
        for name, value in node.attrib.items():
            if name.endswith("NodeRef") or name == "colorNodeID":
                if value not in ids:
                    problems.append(f"{node.get('id')}.{name} = {value}: no such node")
        entry = {"tag": node.tag, "id": node.get("id"), "name": node.get("name")}
        if "visibility" in node.attrib:
            entry["visibility"] = node.get("visibility")
        if "fileName" in node.attrib:
            relative = urllib.parse.unquote(node.get("fileName"))
            entry["file"] = relative
            if os.path.isabs(relative):
                problems.append(f"{node.get('id')}: absolute fileName {relative}")
            if not os.path.isfile(os.path.join(folder, relative)):
                problems.append(f"{node.get('id')}: fileName {relative} does not exist beside the scene")
        for key in ("coordinateSystem", "storageNodeRef", "displayNodeRef", "colorNodeID"):
            if key in node.attrib:
                entry[key] = node.get(key)
        nodes.append(entry)
    if problems:
        print("\n".join(problems), file=sys.stderr)
        sys.exit(1)
    print(json.dumps({"nodes": nodes}))


if __name__ == "__main__":
    main(sys.argv[1])

"""What wrapping changes on a user's material or world, recorded on it (custom property WRAP_KEY)
so that unwrapping restores it exactly, also after save and reload and whatever the user renamed:
the retargeted output carries a mark of its own (USER_OUTPUT_KEY)."""
import json

from .. import names


def is_wrapped(idb):
    return idb is not None and names.WRAP_KEY in idb


def record(idb, out_node):
    idb[names.WRAP_KEY] = json.dumps({"output": out_node.name, "target": out_node.target,
                                      "active": bool(out_node.is_active_output), "mute": bool(out_node.mute)})
    out_node[names.USER_OUTPUT_KEY] = 1


def retarget(out_node):
    """Leave the user's output to Cycles: ALL becomes CYCLES; an Eevee-only one is muted."""
    if out_node.target == "ALL":
        out_node.target = "CYCLES"
    else:
        out_node.mute = True


def user_output(idb):
    """The user's output that wrapping retargeted: by its mark, else by its recorded name."""
    tree = idb.node_tree
    if tree is None or not is_wrapped(idb):
        return None
    marked = [n for n in tree.nodes if n.get(names.USER_OUTPUT_KEY) is not None]
    if marked:
        return marked[0]
    return tree.nodes.get(json.loads(idb[names.WRAP_KEY])["output"])


def unwrap(idb):
    """Every node of ours out, the user's output as it was recorded."""
    if not is_wrapped(idb):
        return
    rec = json.loads(idb[names.WRAP_KEY])
    tree = idb.node_tree
    if tree is not None:
        for n in [n for n in tree.nodes if n.get(names.TAG) is not None]:
            tree.nodes.remove(n)
        out = user_output(idb)
        if out is not None:
            if names.USER_OUTPUT_KEY in out:
                del out[names.USER_OUTPUT_KEY]
            out.target = rec["target"]
            out.mute = rec.get("mute", False)
            if rec["active"]:
                out.is_active_output = True
    del idb[names.WRAP_KEY]


def bypass(tree, keep_input, output):
    """Feed what `output` fed from what fed `keep_input` (a node taken out of a chain)."""
    src = keep_input.links[0].from_socket if keep_input.links else None
    targets = [link.to_socket for link in output.links]
    if src is not None:
        for t in targets:
            tree.links.new(src, t)

"""Draw a Muslin panel into a recording stand-in for UILayout (bpy tests only)."""

from __future__ import annotations

import bpy


class RecordingLayout:
    """Stands in for UILayout: records what the panel draws and checks it refers to real things."""

    def __init__(self, calls):
        self.calls = calls

    def __getattr__(self, name):
        if name in ("column", "row", "box", "split"):
            return lambda *a, **k: RecordingLayout(self.calls)
        raise AttributeError(name)

    def __setattr__(self, name, value):
        object.__setattr__(self, name, value)

    def prop(self, data, prop, **kwargs):
        assert prop in data.bl_rna.properties, prop
        assert set(kwargs) <= set(bpy.types.UILayout.bl_rna.functions["prop"].parameters.keys()), kwargs
        self.calls.append(("prop", prop))

    def prop_search(self, data, prop, search_data, search_prop, **kwargs):
        assert prop in data.bl_rna.properties and search_prop in search_data.bl_rna.properties
        self.calls.append(("prop_search", prop))

    def operator(self, idname, **kwargs):
        module, name = idname.split(".")
        assert hasattr(getattr(bpy.ops, module), name), idname
        self.calls.append(("operator", idname))
        return type("OperatorProperties", (), {})()

    def label(self, **kwargs):
        self.calls.append(("label", kwargs.get("text")))


def draw_panel(obj, panel_type: str = "MUSLIN_PT_cloth"):
    """What ``panel_type`` draws for ``obj`` in the current scene: ("operator", idname), ("prop", name), ..."""
    calls = []

    class Context:
        object = obj
        scene = bpy.context.scene

    panel = type("P", (), {"layout": RecordingLayout(calls)})()
    cls = getattr(bpy.types, panel_type)
    assert cls.poll(Context)
    cls.draw(panel, Context)
    return calls

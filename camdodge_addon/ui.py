"""The CamDodge tab in the 3D View sidebar, sections in workflow order."""

import bpy


class CamDodgePanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "CamDodge"


class CAMDODGE_PT_main(CamDodgePanel, bpy.types.Panel):
    bl_label = "CamDodge"

    def draw(self, context):
        layout = self.layout
        layout.label(text="Select a mesh, then work down the sections.")


classes = (CAMDODGE_PT_main,)

register, unregister = bpy.utils.register_classes_factory(classes)

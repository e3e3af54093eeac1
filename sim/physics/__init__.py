"""The physics: the pybullet world (boxes, the gripper on its carriage, soft contacts), the items
(product data, their bodies and internal forces), the static/kinetic friction switch, and the
virtual tactile pads (taxel pressures synthesised from contacts, read into measurements)."""

__all__ = ["world", "world_config", "planar_body", "net_links", "products", "product_schema", "product_kinds", "builders", "friction", "pad_kernel",
           "pad_synthesis", "sensors"]

"""Air-to-air dataset generation: crops (and optionally full frames) with a CSV manifest,
exporters to YOLO / COCO / the published annotation line, and a statistics figure."""

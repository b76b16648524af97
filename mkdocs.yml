site_name: shelftote
site_description: The MIT-Princeton APC 2016 / ARC 2017 benchmarks as a Python toolkit
docs_dir: docs
site_dir: site
strict: true
theme:
  name: mkdocs
nav:
  - Home: index.md
  - Install: install.md
  - Quickstart: quickstart.md
  - Command line: cli.md
  - Evaluation:
      - Overview: evaluation.md
      - Pose: tasks/pose.md
      - Segmentation: tasks/segmentation.md
      - Suction and grasp: tasks/affordances.md
      - Recognition: tasks/recognition.md
      - Pushing for grasping: tasks/push-grasp.md
      - Throwing: tasks/throw.md
  - The real data: real-data.md
  - BOP and COCO: bop-coco.md
  - Generators: generators.md
  - Formats: formats.md
  - Writing a method: writing-a-method.md
  - Adding a task, dataset or generator: adding-a-task.md
  - Layout and layering: layout.md
  - Results measured here: results.md

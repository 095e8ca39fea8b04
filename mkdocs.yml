site_name: aiosugar
site_description: asyncio-native event-driven orchestration for ROS 2 Jazzy
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_symbol_type_heading: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: false
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: true
            merge_init_into_class: true
            heading_level: 2

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Guides:
      - Getting started: guides/getting-started.md
      - Recipes: guides/recipes.md
      - The bridge: guides/bridge.md
      - Components: guides/components.md
      - The Launcher: guides/launcher.md
      - The command line: guides/cli.md
      - Resilience: guides/resilience.md
      - Testing: guides/testing.md
  - Reference:
      - Overview: reference/index.md
      - aiosugar: reference/aiosugar.md
      - aiosugar.actions: reference/actions.md
      - aiosugar.errors: reference/errors.md
      - aiosugar.routing: reference/routing.md
      - aiosugar.testing: reference/testing.md
      - aiosugar.ros: reference/ros.md
      - aiosugar.ros.abc: reference/ros-abc.md
      - aiosugar.ros.errors: reference/ros-errors.md
      - aiosugar.ros.types: reference/ros-types.md
      - aiosugar.ros.executors: reference/ros-executors.md
      - aiosugar.ros.timers: reference/ros-timers.md
      - aiosugar.ros.domain: reference/ros-domain.md
      - Interfaces: reference/interfaces.md
  - Design: design.md
  - Benchmarks: benchmarks.md
  - Migrating from Sugarcoat: migrating-from-sugarcoat.md

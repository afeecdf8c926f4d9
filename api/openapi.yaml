openapi: 3.1.0
info:
  title: hemibake
  version: 0.1.0
  summary: Bakes diffuse global illumination (hemicube radiosity) into glTF scenes.
  description: |
    POST a scene, poll the job, download the baked glTF (vertex colours) or JSON.
    The contract in words is API.md; this file is its machine-readable form and a test
    checks that it lists exactly the routes of the router and exactly the solve parameters
    the service accepts. Errors are RFC 9457 problem documents.
  license:
    name: MIT OR Apache-2.0
    identifier: MIT OR Apache-2.0
servers:
  - url: http://127.0.0.1:8080
    description: the default address of `hemibake serve`
tags:
  - name: jobs
  - name: service
  - name: page
paths:
  /:
    get:
      tags: [page]
      operationId: webPage
      security: []
      summary: The web page, a client of this API for people.
      description: |
        An HTML page served by the binary itself: its scripts, styles and icon are under
        `/ui/` and nothing is fetched from any other host (a content security policy allows
        this origin alone). It submits scenes, lists every job the server holds, follows
        them through their event streams, shows previews and statistics, orbits the baked
        result in WebGL, downloads, cancels and deletes. It uses no endpoint but the ones
        below.
      responses:
        "200":
          description: The page.
          content:
            text/html:
              schema: {type: string}
  /ui/{asset}:
    get:
      tags: [page]
      operationId: webAsset
      security: []
      summary: One of the web page's files.
      parameters:
        - name: asset
          in: path
          required: true
          schema:
            type: string
            enum: [app.js, viewer.js, style.css, icon.svg]
      responses:
        "200":
          description: The file (no-cache; the same content security policy as the page).
          content:
            text/javascript:
              schema: {type: string}
            text/css:
              schema: {type: string}
            image/svg+xml:
              schema: {type: string}
        "404": {$ref: "#/components/responses/NotFound"}
  /healthz:
    get:
      tags: [service]
      operationId: healthz
      security: []
      summary: Liveness and load.
      responses:
        "200":
          description: The service is up.
          content:
            application/json:
              schema:
                type: object
                required: [status]
                properties:
                  status: {const: ok}
                  version: {type: string}
                  workers: {type: integer, minimum: 1}
                  queued: {type: integer, minimum: 0}
                  running: {type: integer, minimum: 0}
                  memory:
                    type: object
                    description: the memory budget (--memory-budget-mb) and what is reserved against it now
                    properties:
                      budget_bytes: {type: integer, minimum: 0}
                      reserved_bytes: {type: integer, minimum: 0}
        "503": {$ref: "#/components/responses/Unavailable"}
  /v1/jobs:
    post:
      tags: [jobs]
      operationId: submitJob
      summary: Submit a scene to bake.
      description: |
        The upload is parsed, its parameters validated against the scene and the scene
        meshed before the answer: a job that is accepted can run. Checks run in this order:
        content type (415), parameter names (400), queue room (429), size (413), memory for
        the upload (429), the scene (422), parameter values (400), the mesh counted before it
        is made (400 when the sizes would pass 4,000,000 elements), the job's memory estimate
        (400 when it exceeds the whole budget, 429 with Retry-After while the budget is held
        by other uploads and jobs).
      parameters:
        - {$ref: "#/components/parameters/method"}
        - {$ref: "#/components/parameters/resolution"}
        - {$ref: "#/components/parameters/element_size"}
        - {$ref: "#/components/parameters/patch_size"}
        - {$ref: "#/components/parameters/object_elements"}
        - {$ref: "#/components/parameters/refine"}
        - {$ref: "#/components/parameters/refine_contrast"}
        - {$ref: "#/components/parameters/contacts"}
        - {$ref: "#/components/parameters/resample"}
        - {$ref: "#/components/parameters/tolerance"}
        - {$ref: "#/components/parameters/max_shots"}
        - {$ref: "#/components/parameters/time_limit"}
        - {$ref: "#/components/parameters/samples"}
        - {$ref: "#/components/parameters/rotate"}
        - {$ref: "#/components/parameters/seed"}
        - {$ref: "#/components/parameters/batch"}
        - {$ref: "#/components/parameters/transfer"}
        - {$ref: "#/components/parameters/form_factors"}
        - {$ref: "#/components/parameters/exposure"}
        - {$ref: "#/components/parameters/output"}
        - {$ref: "#/components/parameters/lightmap_texels"}
        - {$ref: "#/components/parameters/aggregate"}
        - {$ref: "#/components/parameters/ff_format"}
        - {$ref: "#/components/parameters/force_full"}
        - {$ref: "#/components/parameters/keep_transport"}
        - {$ref: "#/components/parameters/quality"}
        - {$ref: "#/components/parameters/cache"}
      requestBody:
        required: true
        content:
          model/gltf-binary:
            schema: {type: string, contentMediaType: model/gltf-binary}
          model/gltf+json:
            schema:
              type: object
              description: a glTF 2.0 document whose buffers are data URIs
          multipart/form-data:
            schema:
              type: object
              description: |
                A .gltf with the files it names (what Blender's "glTF Separate" export
                writes): the part named `scene` is the .gltf (or a .glb), and every other part
                is a file one of its buffer or image URIs names, the part named by that URI
                (percent-decoded or not). A URI with a scheme, an absolute path or `..` is
                refused; a missing part, a part no URI names, or two parts for one file is a
                422 naming it. The upload limit covers the whole body.
              required: [scene]
              properties:
                scene: {type: string, contentMediaType: model/gltf+json}
              additionalProperties: {type: string, contentMediaType: application/octet-stream}
      responses:
        "202":
          description: |
            Accepted and queued; or, when a succeeded job has the same result cache key (the
            scene's bytes, the effective parameters after presets and defaults, the solver
            version), answered at once: a new job already `succeeded` with that result
            (`cached: true`, `X-Cache: hit`), also across restarts on the same store.
          headers:
            Location:
              description: the job's status URL
              schema: {type: string, example: /v1/jobs/5f0c2d0e8c8b4d6c9f1e2a3b4c5d6e7f}
            X-Cache:
              description: hit (answered from a stored result) or miss (queued to solve)
              schema: {enum: [hit, miss]}
          content:
            application/json:
              schema:
                type: object
                required: [id, status, links]
                properties:
                  id: {type: string}
                  status: {enum: [queued, succeeded]}
                  cached: {const: true, description: "present on a cache hit"}
                  links: {$ref: "#/components/schemas/Links"}
          links:
            GetJob:
              operationId: getJob
              parameters: {id: "$response.body#/id"}
              description: the job's status
            GetResult:
              operationId: getResult
              parameters: {id: "$response.body#/id"}
              description: the job's result, once it has succeeded
            DeleteJob:
              operationId: deleteJob
              parameters: {id: "$response.body#/id"}
              description: cancel the job, or forget it once finished
        "400": {$ref: "#/components/responses/BadParameter"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
        "415": {$ref: "#/components/responses/UnsupportedMediaType"}
        "422": {$ref: "#/components/responses/InvalidScene"}
        "429": {$ref: "#/components/responses/QueueFull"}
        "503": {$ref: "#/components/responses/Unavailable"}
    get:
      tags: [jobs]
      operationId: listJobs
      summary: Every job's status, oldest first.
      parameters:
        - name: status
          in: query
          description: only the jobs in this state
          schema: {$ref: "#/components/schemas/State"}
      responses:
        "200":
          description: The jobs the service remembers (at most `--history`).
          content:
            application/json:
              schema:
                type: array
                items: {$ref: "./schemas/job.schema.json"}
        "400": {$ref: "#/components/responses/BadParameter"}
        "503": {$ref: "#/components/responses/Unavailable"}
  /v1/jobs/{id}:
    parameters:
      - {$ref: "#/components/parameters/id"}
    get:
      tags: [jobs]
      operationId: getJob
      summary: A job's status, progress and statistics.
      responses:
        "200":
          description: The job status.
          content:
            application/json:
              schema: {$ref: "./schemas/job.schema.json"}
        "404": {$ref: "#/components/responses/NotFound"}
        "503": {$ref: "#/components/responses/Unavailable"}
    delete:
      tags: [jobs]
      operationId: deleteJob
      summary: Cancel a queued or running job; forget a finished one.
      description: |
        A queued or running job ends as `cancelled` at once (a running solve stops within
        one batch of shots, freeing its worker). A finished job is forgotten with its result:
        its URLs answer 404 afterwards.
      responses:
        "204": {description: "Cancelled or forgotten."}
        "404": {$ref: "#/components/responses/NotFound"}
        "503": {$ref: "#/components/responses/Unavailable"}
  /v1/jobs/{id}/result:
    parameters:
      - {$ref: "#/components/parameters/id"}
    get:
      tags: [jobs]
      operationId: getResult
      summary: The baked .glb (output=gltf or lightmap) or the solution JSON (output=json).
      description: >-
        The baked .glb is the uploaded asset itself plus the light: every object of the input
        at its index with its JSON as written and every accessor with its data (buffers merged
        into the GLB buffer, images embedded); each placed primitive gains COLOR_0 (light ×
        exposure, clamped to [0, 1]) and _RADIOSITY (linear exitant radiance) under a baked
        KHR_materials_unlit copy of its material (appended), so that base colour factor ×
        texture × COLOR_0 shows the radiosity × exposure; on the input's own vertices where it
        is as fine as the elements, else on the elements' faces with the input's attributes
        interpolated. Compressed geometry (meshopt, Draco) comes back decoded. See the
        README's Baking section.
      responses:
        "200":
          description: The result.
          headers:
            Content-Disposition:
              schema: {type: string, example: 'attachment; filename="5f0c....glb"'}
          content:
            model/gltf-binary:
              schema: {type: string, contentMediaType: model/gltf-binary}
            application/json:
              schema: {$ref: "./schemas/solution.schema.json"}
        "404": {$ref: "#/components/responses/NotFound"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "409": {$ref: "#/components/responses/NotFinished"}
        "410": {$ref: "#/components/responses/Expired"}
  /v1/jobs/{id}/form-factors:
    parameters:
      - {$ref: "#/components/parameters/id"}
    get:
      tags: [jobs]
      operationId: getFormFactors
      summary: The form factors of a job submitted with form_factors=true (or aggregate=node, or ff_format=safetensors).
      responses:
        "200":
          description: |
            Elements and their CSR rows (aggregate=none), or the node-to-node matrix
            (aggregate=node: method, resolution, aggregate, surfaces, matrix); as JSON, or as a
            safetensors file with ff_format=safetensors (tensors row_offsets U64, columns U32,
            values F32, areas F64 and the patches in the header's __metadata__; or matrix F64
            and areas F64 with the surfaces in the metadata).
          content:
            application/json:
              schema:
                oneOf:
                  - {$ref: "./schemas/solution.schema.json"}
                  - {$ref: "#/components/schemas/SurfaceFormFactors"}
            application/octet-stream:
              schema: {type: string, contentMediaType: application/octet-stream}
        "404": {$ref: "#/components/responses/NotFound"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "409": {$ref: "#/components/responses/NotFinished"}
        "410": {$ref: "#/components/responses/Expired"}
  /v1/jobs/{id}/events:
    parameters:
      - {$ref: "#/components/parameters/id"}
    get:
      tags: [jobs]
      operationId: jobEvents
      summary: A job's states and progress as Server-Sent Events, ending with its final status.
      description: |
        `text/event-stream`. A `state` event (id `N`, the state's number from 1) for every
        state the job enters, data `{"status", "at"}`, none missed; while it runs, a
        `progress` event (id `N.k`) whenever its progress moved (looked at every 100 ms),
        data `{"shots", "unshot_fraction", "elapsed_ms", "stage"}`; once it is finished, a
        `status` event (id `N.end`) whose data is the whole status, as `GET /v1/jobs/{id}`
        answers it, and the stream ends. A client that reconnects with `Last-Event-ID`
        gets the states after the one that id names (and the progress and final status);
        comments keep an idle stream open.
      parameters:
        - name: Last-Event-ID
          in: header
          required: false
          description: the id of the last event received (N, N.k or N.end)
          schema: {type: string, pattern: "^[0-9]+(\\.([0-9]+|end))?$"}
      responses:
        "200":
          description: The event stream; the schema is each event's.
          content:
            text/event-stream:
              schema:
                type: object
                required: [event, id, data]
                properties:
                  event: {enum: [state, progress, status]}
                  id: {type: string, pattern: "^[0-9]+(\\.([0-9]+|end))?$"}
                  data:
                    type: string
                    contentMediaType: application/json
                    description: "state: {status, at}; progress: {shots, unshot_fraction, elapsed_ms, stage}; status: the job status"
        "400":
          description: Last-Event-ID is not an id this stream sends.
          content:
            application/problem+json:
              schema: {$ref: "#/components/schemas/Problem"}
        "404": {$ref: "#/components/responses/NotFound"}
        "503": {$ref: "#/components/responses/Unavailable"}
  /v1/jobs/{id}/preview.png:
    parameters:
      - {$ref: "#/components/parameters/id"}
    get:
      tags: [jobs]
      operationId: jobPreview
      summary: The baked result drawn to a PNG on the server.
      description: |
        The baked .glb's COLOR_0 (exposed as the download is), drawn by a software
        rasterizer: from the scene's first perspective glTF camera (`camera=auto`), its
        `n`th (`camera=n`), or a view that frames the scene (`camera=framed`, and `auto`
        when the scene has no camera): from outside its bounding sphere along the axis that
        shows the most front-facing area less what it looks through, so a room open on one
        side is seen through its opening. Back faces of single-sided materials are not drawn.
      parameters:
        - {name: width, in: query, required: false, description: "pixels (default 512)", schema: {type: integer, minimum: 1, maximum: 4096}}
        - {name: height, in: query, required: false, description: "pixels (default 512); width × height at most 4194304", schema: {type: integer, minimum: 1, maximum: 4096}}
        - {name: camera, in: query, required: false, description: "auto, framed, or a camera's number", schema: {type: string, pattern: "^(auto|framed|[0-9]+)$"}}
      responses:
        "200":
          description: The preview.
          content:
            image/png:
              schema: {type: string, contentMediaType: image/png}
        "400": {$ref: "#/components/responses/BadParameter"}
        "404": {$ref: "#/components/responses/NotFound"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "409":
          description: The job has not succeeded, or its output is json or lightmap (a preview draws the baked .glb's vertex colours).
          content:
            application/problem+json:
              schema: {$ref: "#/components/schemas/Problem"}
        "410": {$ref: "#/components/responses/Expired"}
        "429":
          description: The memory budget cannot hold the drawing now (Retry-After).
          content:
            application/problem+json:
              schema: {$ref: "#/components/schemas/Problem"}
  /v1/jobs/{id}/camera:
    parameters:
      - {$ref: "#/components/parameters/id"}
    get:
      tags: [jobs]
      operationId: jobCamera
      summary: Where the preview of the same size and camera looks from, without drawing it.
      description: |
        The view `preview.png` with the same `width`, `height` and `camera` is drawn from, so
        that a client's own 3-D view of the result (the web page's) starts where the preview
        does. Lengths are in the scene's units, in glTF's world frame (+Y up); the same
        errors as the preview.
      parameters:
        - {name: width, in: query, required: false, description: "pixels (default 512)", schema: {type: integer, minimum: 1, maximum: 4096}}
        - {name: height, in: query, required: false, description: "pixels (default 512); width × height at most 4194304", schema: {type: integer, minimum: 1, maximum: 4096}}
        - {name: camera, in: query, required: false, description: "auto, framed, or a camera's number", schema: {type: string, pattern: "^(auto|framed|[0-9]+)$"}}
      responses:
        "200":
          description: The framing.
          content:
            application/json:
              schema:
                type: object
                additionalProperties: false
                required: [camera, gltf_camera, centre, radius]
                properties:
                  camera:
                    type: object
                    additionalProperties: false
                    required: [eye, forward, up, yfov]
                    properties:
                      eye: {$ref: "#/components/schemas/Vec3"}
                      forward: {$ref: "#/components/schemas/Vec3", description: "unit direction of view"}
                      up: {$ref: "#/components/schemas/Vec3", description: "unit, square to forward"}
                      yfov: {type: number, exclusiveMinimum: 0, description: "vertical field of view, radians"}
                  gltf_camera:
                    description: the glTF camera used (its number among the scene's perspective cameras), or null for a framed view
                    type: [integer, "null"]
                    minimum: 0
                  centre: {$ref: "#/components/schemas/Vec3", description: "centre of a sphere around the baked scene"}
                  radius: {type: number, minimum: 0, description: "that sphere's radius"}
        "400": {$ref: "#/components/responses/BadParameter"}
        "404": {$ref: "#/components/responses/NotFound"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "409":
          description: The job has not succeeded, or its output is json.
          content:
            application/problem+json:
              schema: {$ref: "#/components/schemas/Problem"}
        "410": {$ref: "#/components/responses/Expired"}
        "429":
          description: The memory budget cannot hold the scene's triangles now (Retry-After).
          content:
            application/problem+json:
              schema: {$ref: "#/components/schemas/Problem"}
  /v1/jobs/{id}/relight:
    parameters:
      - {$ref: "#/components/parameters/id"}
    post:
      tags: [jobs]
      operationId: relightJob
      summary: A new job that solves a job's scene with new emission and lights on its kept transport.
      description: |
        The job must have succeeded with keep_transport=true. The body names what changes;
        keys are glTF material / light names, or indices written as strings; anything not
        named keeps its value; a material that did not emit may start to. The new job keeps
        the parent's parameters (output format, exposure, tolerance), draws no hemicube and
        builds no BSP tree; its status has `parent`, and its result is a baked glb / JSON
        like any other. A relight of a relight starts from the relit scene.
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              additionalProperties: false
              properties:
                materials:
                  type: object
                  additionalProperties:
                    type: object
                    additionalProperties: false
                    properties:
                      emission:
                        description: emitted radiance in nits (emissiveFactor × KHR_materials_emissive_strength)
                        type: array
                        items: {type: number, minimum: 0}
                        minItems: 3
                        maxItems: 3
                lights:
                  type: object
                  additionalProperties:
                    type: object
                    additionalProperties: false
                    properties:
                      intensity: {type: number, minimum: 0, description: "candela (point, spot) or lux (directional)"}
                      color:
                        type: array
                        items: {type: number, minimum: 0}
                        minItems: 3
                        maxItems: 3
            example: {"materials": {"light": {"emission": [17, 12, 4]}}, "lights": {"sun": {"intensity": 5000, "color": [1, 0.9, 0.8]}}}
      responses:
        "202":
          description: Accepted and queued; `links.parent` is the job relit.
          headers:
            Location:
              description: the new job's status URL
              schema: {type: string}
          content:
            application/json:
              schema:
                type: object
                required: [id, status, links]
                properties:
                  id: {type: string}
                  status: {const: queued}
                  links: {type: object}
        "400":
          description: The body is not JSON, or names a field, material or light the scene does not have, or a value that is negative or not finite; `field` names it (e.g. materials.light.emission[1]).
          content:
            application/problem+json:
              schema: {$ref: "#/components/schemas/Problem"}
        "404": {$ref: "#/components/responses/NotFound"}
        "503": {$ref: "#/components/responses/Unavailable"}
        "409":
          description: The job has not succeeded, or it kept no transport (submit it with keep_transport=true).
          content:
            application/problem+json:
              schema: {$ref: "#/components/schemas/Problem"}
        "410": {$ref: "#/components/responses/Expired"}
        "413": {$ref: "#/components/responses/PayloadTooLarge"}
# A server started with --require-token, or on an address other machines can reach, needs
# `Authorization: Bearer TOKEN` on every request but /healthz and the web page's files, and
# answers 401 (problem type urn:hemibake:problem:unauthorized, WWW-Authenticate: Bearer)
# without it; a loopback server started without a token needs none.
security:
  - {}
  - bearerAuth: []
components:
  securitySchemes:
    bearerAuth:
      type: http
      scheme: bearer
      description: the token given to `hemibake serve` with --token-file or HEMIBAKE_TOKEN
  parameters:
    id:
      name: id
      in: path
      required: true
      schema: {type: string}
    method:
      name: method
      in: query
      description: hemicube visibility variant
      schema:
        enum: [bitbuffer, bsp-front-to-back, bsp-back-to-front, zbuffer]
        default: bitbuffer
    resolution:
      name: resolution
      in: query
      description: "hemicube top face N × N, side faces N × N/2; even. Default: the preset's (256 without one), doubled for each halving of an explicit element_size below the preset's (or the defaults' diagonal / 40), up to 1024"
      schema: {type: integer, minimum: 8, maximum: 4096, multipleOf: 2, default: 256}
      example: 64
    element_size:
      name: element_size
      in: query
      description: longest edge of a receiver element (scene units); 0 = no subdivision; default the bounding-box diagonal / 40
      schema: {type: number, minimum: 0}
      example: 0.1
    patch_size:
      name: patch_size
      in: query
      description: longest edge of a shooting patch, 0 or ≥ element_size (a smaller one is a 400); 0 = patches are the elements; default 4 × element_size
      schema: {type: number, minimum: 0}
    refine:
      name: refine
      in: query
      description: "adaptive elements: after the solve, the elements whose irradiance differs from a neighbour's (one surface, normals within 30°) by more than refine_contrast are halved, the mesh closed so it has no T-vertex, and the scene solved again, up to this many passes; the mesh may grow to 4 times its unrefined elements (the job's memory estimate allows for it); a pass that does not converge is dropped; ignored with form_factors, keep_transport or element_size=0; default 0, in every preset too (README: Adaptive elements)"
      schema: {type: integer, minimum: 0, maximum: 4}
    refine_contrast:
      name: refine_contrast
      in: query
      description: the relative irradiance difference |E_i − E_j| / max(E_i, E_j) between neighbouring elements above which both are refined; default 0.2
      schema: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
    contacts:
      name: contacts
      in: query
      description: "contact (D0) meshing: a triangle cut into patches is first triangulated along the lines where other triangles touch or pass through it (a crate on the floor, a column through a slab), so that no patch or element straddles one, and the bake does not average a vertex across one; ignored with form_factors and element_size=0; default true (README: Contact meshing)"
      schema: {type: boolean, default: true}
    resample:
      name: resample
      in: query
      description: "with one sample point per shooting patch (samples=1), a row whose near receivers' element transfers and what its one hemicube drew of them differ by more than 2% of the row is drawn again from 2 × 2 points: the one point stands where the patch's near geometry looks other than from most of the patch (a sliver of floor along a crate, a wall patch across a slab); default true at quality high and reference, else false (README: Resampled rows)"
      schema: {type: boolean}
    object_elements:
      name: object_elements
      in: query
      description: elements at least per glTF node's bounding-box diagonal; a node smaller than this many element sizes is meshed at its own diagonal / object_elements (never finer than element_size / 8, patches in proportion); 0 = off; default the preset's (draft 0, medium 2, high and reference 4), else 0
      schema: {type: number, minimum: 0, default: 0}
      example: 6
    tolerance:
      name: tolerance
      in: query
      description: stop when unshot power < tolerance × emitted power
      schema: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.001}
    max_shots:
      name: max_shots
      in: query
      description: hard cap on shooting steps
      schema: {type: integer, minimum: 1}
    time_limit:
      name: time_limit
      in: query
      description: seconds of solving before the solver stops where it is
      schema: {type: number, exclusiveMinimum: 0}
    samples:
      name: samples
      in: query
      description: hemicube sample points per shooting patch (a square)
      schema: {enum: [1, 4, 9, 16, 25, 36, 49, 64], default: 1}
    rotate:
      name: rotate
      in: query
      description: turn each shot's hemicube by a pseudo-random angle about its normal
      schema: {type: boolean, default: false}
    seed:
      name: seed
      in: query
      description: seed of the rotations
      schema: {type: integer, minimum: 0, maximum: 18446744073709551615, default: 0}
    batch:
      name: batch
      in: query
      description: patches shot together, their hemicubes in parallel; results depend on batch, not on the cores
      schema: {type: integer, minimum: 1, maximum: 256, default: 8}
    transfer:
      name: transfer
      in: query
      description: how a shot reaches receivers; analytic = closed-form point-to-polygon factors with hemicube visibility
      schema: {enum: [analytic, hemicube], default: analytic}
    form_factors:
      name: form_factors
      in: query
      description: also compute and keep the element form-factor matrix (solved by Gauss–Seidel)
      schema: {type: boolean, default: false}
    exposure:
      name: exposure
      in: query
      description: scale before COLOR_0 is clamped to [0, 1]; auto maps the brightest non-emitting element to 1
      schema:
        oneOf:
          - {const: auto}
          - {type: number, exclusiveMinimum: 0}
        default: auto
    output:
      name: output
      in: query
      description: "what /result returns: gltf, the input asset with the light in vertex colours (COLOR_0, _RADIOSITY) under unlit copies of its materials; json, the solution document; lightmap, the input asset with its triangles kept and the light in lightmaps (MOZ_lightmap on lit copies of its materials, texels E/π × exposure as sRGB PNG pages plus linear 16-bit PNGs; README: Lightmaps)"
      schema: {enum: [gltf, json, lightmap], default: gltf}
    lightmap_texels:
      name: lightmap_texels
      in: query
      description: "lightmap texels per scene unit, with output=lightmap only; default about 2^20 texels shared out by area; more than 16 Mi texels in all is a 400 naming this parameter"
      schema: {type: number, exclusiveMinimum: 0}
    aggregate:
      name: aggregate
      in: query
      description: form factors per element (none) or per glTF node (node, the area-weighted surface-to-surface matrix); node implies form_factors=true
      schema: {enum: [none, node], default: none}
    ff_format:
      name: ff_format
      in: query
      description: encoding of the form-factor download; safetensors (the CSR arrays, or the node matrix) implies form_factors=true
      schema: {enum: [json, safetensors], default: json}
    force_full:
      name: force_full
      in: query
      description: simulate every effect even where the solve plan would skip it (for checking)
      schema: {type: boolean, default: false}
    keep_transport:
      name: keep_transport
      in: query
      description: "keep the transport (every patch's row once, from the geometry alone, and each punctual light's factor per element) for relighting; the bake then solves with those rows (README: relighting); its size is estimated before the solve (memory.estimated_bytes); not with form_factors, aggregate or ff_format"
      schema: {type: boolean, default: false}
    cache:
      name: cache
      in: query
      description: "false: solve even when a succeeded job has the same key (the result cache); not a solve parameter, so not part of the key"
      schema: {type: boolean, default: true}
    quality:
      name: quality
      in: query
      description: "a preset for resolution, element size, samples and tolerance (README: presets); explicit parameters override it"
      schema: {enum: [draft, medium, high, reference]}
      example: draft
  schemas:
    Vec3:
      type: array
      items: {type: number}
      minItems: 3
      maxItems: 3
    State:
      enum: [queued, running, succeeded, failed, cancelled, expired]
    SurfaceFormFactors:
      type: object
      required: [method, resolution, aggregate, surfaces, matrix]
      properties:
        method: {type: string}
        resolution: {type: integer}
        aggregate: {const: node}
        surfaces:
          type: array
          items:
            type: object
            required: [node, area, elements]
            properties:
              node: {type: string}
              index: {type: integer, description: "the glTF node index"}
              area: {type: number}
              elements: {type: integer}
        matrix:
          type: array
          description: "matrix[a][b] = F(A → B)"
          items: {type: array, items: {type: number, minimum: 0}}
        stats: {$ref: "./schemas/stats.schema.json"}
    Links:
      type: object
      required: [self, result]
      properties:
        self: {type: string}
        result: {type: string}
        form_factors: {type: string}
    Problem:
      type: object
      description: RFC 9457 problem details, with hemibake's extension members
      required: [type, title, status, detail]
      properties:
        type: {type: string, format: uri, example: "urn:hemibake:problem:bad-parameter"}
        title: {type: string}
        status: {type: integer}
        detail: {type: string}
        parameter: {type: string, description: "the parameter at fault (400)"}
        element: {type: string, description: "the glTF element at fault (422), e.g. meshes[2].primitives[0]"}
        limit_bytes: {type: integer, description: "the upload limit (413)"}
        retry_after: {type: integer, description: "seconds, as in Retry-After (429)"}
  responses:
    BadParameter:
      description: A parameter is unknown, repeated or out of range; `parameter` names it and `detail` the allowed range.
      content:
        application/problem+json:
          schema: {$ref: "#/components/schemas/Problem"}
    PayloadTooLarge:
      description: The upload is larger than `--max-upload-mb`.
      content:
        application/problem+json:
          schema: {$ref: "#/components/schemas/Problem"}
    UnsupportedMediaType:
      description: The content type is none of model/gltf-binary, model/gltf+json and multipart/form-data (with a boundary).
      content:
        application/problem+json:
          schema: {$ref: "#/components/schemas/Problem"}
    InvalidScene:
      description: The scene is invalid (`detail` and `element` name the glTF element) or refers to an external file.
      content:
        application/problem+json:
          schema: {$ref: "#/components/schemas/Problem"}
    QueueFull:
      description: |
        Come back later: every queue slot (`--queue`) is taken (type queue-full), or the
        memory budget (`--memory-budget-mb`) is held by other uploads and jobs, or every
        admission slot (`--admissions`) stayed busy (type busy).
      headers:
        Retry-After:
          description: seconds, from the mean duration of recent jobs
          schema: {type: integer, minimum: 1}
      content:
        application/problem+json:
          schema: {$ref: "#/components/schemas/Problem"}
    Unavailable:
      description: The server is shutting down and accepts no new jobs (shutting-down), or its job store (a bake farm's database) cannot be reached (store-unavailable).
      content:
        application/problem+json:
          schema: {$ref: "#/components/schemas/Problem"}
    NotFound:
      description: No such job (never submitted, deleted, or beyond `--history`), or the job was not submitted with form_factors=true.
      content:
        application/problem+json:
          schema: {$ref: "#/components/schemas/Problem"}
    NotFinished:
      description: The job is queued or running, or it failed or was cancelled and has no result.
      content:
        application/problem+json:
          schema: {$ref: "#/components/schemas/Problem"}
    Expired:
      description: The job succeeded but its result was dropped to keep within `--result-budget-mb`.
      content:
        application/problem+json:
          schema: {$ref: "#/components/schemas/Problem"}

// Validates api/openapi.yaml against the OpenAPI 3.1 schema. The validator resolves only
// internal references, so the spec's external JSON Schemas (api/schemas/*.schema.json) are
// inlined under components/schemas first, their cross-references rewritten to match.
import { readFileSync, readdirSync } from "node:fs";
import { Validator } from "@seriousme/openapi-schema-validator";
import YAML from "yaml";

const api = new URL("../api/", import.meta.url);
const spec = YAML.parse(readFileSync(new URL("openapi.yaml", api), "utf8"));
const local = (file) => `#/components/schemas/${file.replace(".schema.json", "")}`;

function rewrite(node) {
  if (Array.isArray(node)) return node.map(rewrite);
  if (node && typeof node === "object") {
    const out = {};
    for (const [k, v] of Object.entries(node)) {
      if (k === "$ref" && typeof v === "string" && !v.startsWith("#")) {
        const [file, pointer] = v.replace("./schemas/", "").split("#");
        out[k] = pointer ? `${local(file)}${pointer}` : local(file);
      } else if (k !== "$id" && k !== "$schema") {
        out[k] = rewrite(v);
      }
    }
    return out;
  }
  return node;
}

for (const file of readdirSync(new URL("schemas/", api))) {
  const schema = JSON.parse(readFileSync(new URL(`schemas/${file}`, api), "utf8"));
  // A schema's own "#/$defs/..." references become references into its inlined copy.
  const inlined = JSON.parse(
    JSON.stringify(schema).replaceAll('"#/$defs/', `"${local(file)}/$defs/`),
  );
  spec.components.schemas[file.replace(".schema.json", "")] = rewrite(inlined);
}
const validator = new Validator();
const result = await validator.validate(rewrite(spec));
if (!result.valid) {
  console.error(JSON.stringify(result.errors, null, 2));
  process.exit(1);
}
console.log(`api/openapi.yaml: valid OpenAPI ${validator.version}`);

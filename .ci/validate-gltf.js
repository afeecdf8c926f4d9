// Validates glTF files with the Khronos glTF-Validator (npm package gltf-validator) and exits
// non-zero if any has an error. Usage: node .ci/validate-gltf.js FILE...
// The validator is installed by .ci/run into .ci/node_modules (see .ci/package.json).
const fs = require("fs");
const validator = require("gltf-validator");

async function main(files) {
  let failed = 0;
  for (const file of files) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(file)), { maxIssues: 50 });
    const { numErrors, numWarnings, numInfos } = report.issues;
    console.log(`${file}: ${numErrors} errors, ${numWarnings} warnings, ${numInfos} infos`);
    for (const m of report.issues.messages) {
      if (m.severity <= 1) console.log(`  [${m.severity === 0 ? "error" : "warning"}] ${m.code} ${m.pointer || ""}: ${m.message}`);
    }
    if (numErrors > 0) failed += 1;
  }
  if (files.length === 0) {
    console.error("no files to validate");
    process.exit(2);
  }
  process.exit(failed > 0 ? 1 : 0);
}

main(process.argv.slice(2)).catch((e) => {
  console.error(e);
  process.exit(1);
});

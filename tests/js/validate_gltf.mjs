// Validate a glTF / GLB file with the Khronos glTF-Validator (npm gltf-validator) and print its JSON report.
// Usage: node tests/js/validate_gltf.mjs FILE   (exit 0 with the report on stdout; 1 if it cannot run)
import { readFileSync } from "node:fs";
import { basename } from "node:path";
import { validateBytes } from "gltf-validator";

const file = process.argv[2];
if (!file) {
  console.error("usage: node validate_gltf.mjs FILE");
  process.exit(1);
}
try {
  const report = await validateBytes(new Uint8Array(readFileSync(file)),
    { uri: basename(file), maxIssues: 0, writeTimestamp: false });
  process.stdout.write(JSON.stringify(report, null, 2) + "\n");
} catch (error) {
  console.error(`cannot validate ${file}: ${error}`);
  process.exit(1);
}

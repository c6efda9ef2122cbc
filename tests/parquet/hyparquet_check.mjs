// Reads Parquet files with hyparquet (an independent JavaScript reader, tools/node) and prints
// them as JSON for tests/parquet/parquet_hyparquet_test.cpp:
//   node hyparquet_check.mjs NODE_MODULES_DIR FILE.parquet...
// prints {"FILE": {"num_rows": N, "row_groups": G, "created_by": "...", "key_value": {...},
//                  "columns": {"name": [value per row]}}}, int64 values as strings (exact),
// nulls as null, lists as arrays.
import fs from 'node:fs'
import { createRequire } from 'node:module'
import path from 'node:path'
import { pathToFileURL } from 'node:url'

const [modules, ...files] = process.argv.slice(2)
const require = createRequire(path.join(path.resolve(modules), 'resolve.js'))
const load = name => import(pathToFileURL(require.resolve(name)).href)
const { parquetMetadata, parquetReadObjects } = await load('hyparquet')
const { compressors } = await load('hyparquet-compressors')

const out = {}
for (const file of files) {
  const buf = fs.readFileSync(file)
  const ab = buf.buffer.slice(buf.byteOffset, buf.byteOffset + buf.byteLength)
  const md = parquetMetadata(ab)
  const rows = await parquetReadObjects({ file: ab, compressors })
  const names = md.schema[0].num_children ? Object.keys(rows[0] ?? {}) : []
  const columns = {}
  for (const name of names) columns[name] = rows.map(r => r[name])
  const keyValue = {}
  for (const kv of md.key_value_metadata ?? []) keyValue[kv.key] = kv.value
  out[file] = {
    num_rows: Number(md.num_rows),
    row_groups: md.row_groups.length,
    created_by: md.created_by,
    key_value: keyValue,
    columns,
  }
}
process.stdout.write(JSON.stringify(out, (k, v) => (typeof v === 'bigint' ? v.toString() : v)))
